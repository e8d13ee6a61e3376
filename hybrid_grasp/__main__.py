"""``hybrid-grasp`` and ``python -m hybrid_grasp``: the command line (:mod:`hybrid_grasp.cli`).

The package is imported here, inside ``main``, so that a Ctrl-C while it loads (the first second
of a command) is answered in one line like any other interrupt. A Ctrl-C that lands where Python
cannot raise it (inside an import lock's callback, say) reaches ``sys.unraisablehook`` instead of
the code: while the package loads that hook records it, so it is not lost.
"""

from __future__ import annotations

import sys


def main() -> int:
    interrupted: list[bool] = []

    def unraisable(info) -> None:
        if issubclass(info.exc_type, KeyboardInterrupt):
            interrupted.append(True)
        else:
            sys.__unraisablehook__(info)

    sys.unraisablehook = unraisable
    try:
        from .cli import main as command_line
    except KeyboardInterrupt:
        interrupted.append(True)
    finally:
        sys.unraisablehook = sys.__unraisablehook__
    if interrupted:
        print("hybrid-grasp: interrupted while starting; nothing was run", file=sys.stderr)
        return 130
    return command_line()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
