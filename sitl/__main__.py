"""``python -m sitl`` is ``auv-sitl sim``: the SITL process (HIL endpoint, physics, log)."""

import sys

from sitl.cli import main

if __name__ == "__main__":
    sys.exit(main(["sim", *sys.argv[1:]]))
