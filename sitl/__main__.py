"""``python -m sitl`` is ``auv-sitl sim``: the SITL process (HIL endpoint, physics, log)."""

import sys

from auvlink.process import skip_exit_collections
from sitl.cli import main

if __name__ == "__main__":
    skip_exit_collections()
    sys.exit(main(["sim", *sys.argv[1:]]))
