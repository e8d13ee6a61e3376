"""``hybrid-grasp`` and ``python -m hybrid_grasp``: the command line (:mod:`hybrid_grasp.cli`).

The package is imported here, inside ``main``, so that a Ctrl-C while it loads (the first second
of a command) is answered in one line like any other interrupt.
"""

from __future__ import annotations

import sys


def main() -> int:
    try:
        from .cli import main as command_line
    except KeyboardInterrupt:
        print("hybrid-grasp: interrupted while starting; nothing was run", file=sys.stderr)
        return 130
    return command_line()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
