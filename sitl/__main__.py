"""``python -m sitl`` is ``auv-sitl sim``: the SITL process (HIL endpoint, physics, log).

``auv-sitl run`` starts it as ``python -m sitl --args-on-stdin`` before its own checks of the
mission (`auvlink.process.command_line`): the simulator's modules and numba's CPU target load
meanwhile, then its arguments come on stdin.
"""

import sys

from auvlink.process import command_line, skip_exit_collections
from sitl.cli import main


def _start_up() -> None:
    """What `auv-sitl sim` loads before its first step: its modules, numba's CPU target (≈ 0.3 s,
    on the first compiled call)."""
    import numpy as np

    from sitl.cli import build_parser
    from sitl.log.writer import RunLog  # noqa: F401  (imported when `sim` runs)
    from sitl.plant import model, params  # noqa: F401

    build_parser("sim")                 # sitl.sim.simulate and its imports
    model.skew(np.zeros(3))


if __name__ == "__main__":
    skip_exit_collections()
    argv = command_line(sys.argv[1:], _start_up)
    sys.exit(0 if argv is None else main(["sim", *argv]))
