"""``python -m autopilot``: see :mod:`autopilot.cli`.

``auv-sitl run`` starts it as ``python -m autopilot --args-on-stdin`` before its own checks of the
mission (`auvlink.process.command_line`): its modules load meanwhile, then its arguments come on
stdin.
"""

import sys

from autopilot.cli import main
from auvlink.process import command_line, skip_exit_collections


def _start_up() -> None:
    import autopilot.app  # noqa: F401  (what main imports when it runs)


skip_exit_collections()
argv = command_line(sys.argv[1:], _start_up)
raise SystemExit(0 if argv is None else main(argv))
