"""``python -m sitl`` is ``auv-sitl sim``: the SITL process (HIL endpoint, physics, log)."""

import sys

from sitl.cli import main, skip_exit_collections

if __name__ == "__main__":
    skip_exit_collections()
    sys.exit(main(["sim", *sys.argv[1:]]))
