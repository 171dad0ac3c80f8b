"""``python -m autopilot``: see :mod:`autopilot.cli`."""

from autopilot.cli import main
from auvlink.process import skip_exit_collections

skip_exit_collections()
raise SystemExit(main())
