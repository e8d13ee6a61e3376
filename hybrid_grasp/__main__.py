"""``hybrid-grasp`` and ``python -m hybrid_grasp``: the command line (:mod:`hybrid_grasp.cli`).

The package is imported here, inside ``main``, so that a Ctrl-C while it loads (the first second
of a command) is answered in one line like any other interrupt. While it loads, a Ctrl-C is also
recorded before it is raised: one that some code swallows, or that lands where Python cannot
raise it (an import lock's callback, reported to ``sys.unraisablehook``, which then stays
quiet), is not lost.
"""

from __future__ import annotations

import signal
import sys


def main() -> int:
    interrupted: list[bool] = []

    def on_ctrl_c(signum, frame) -> None:
        interrupted.append(True)
        raise KeyboardInterrupt

    def unraisable(info) -> None:
        if issubclass(info.exc_type, KeyboardInterrupt):
            interrupted.append(True)
        else:
            sys.__unraisablehook__(info)

    sys.unraisablehook = unraisable
    signal.signal(signal.SIGINT, on_ctrl_c)
    try:
        from .cli import main as command_line
    except KeyboardInterrupt:
        interrupted.append(True)
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        sys.unraisablehook = sys.__unraisablehook__
    if interrupted:
        print("hybrid-grasp: interrupted while starting; nothing was run", file=sys.stderr)
        return 130
    return command_line()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
