"""``python -m autopilot``: see :mod:`autopilot.cli`."""

from autopilot.cli import main

raise SystemExit(main())
