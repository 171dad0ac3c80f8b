"""``auv-sitl``: one command with a subcommand per job.

User mistakes (bad files, flags, values: the packages' user-error classes, ``USER_ERRORS``) end in
one line on stderr and exit code 2, never a traceback; anything else is a bug and shows its
traceback (exit code 1); Ctrl-C ends with exit code 130.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from autopilot.errors import AutopilotError
from auvlink.errors import ContractError
from auvlink.process import skip_exit_collections
from auvlink.version import VersionAction
from sitl.errors import SitlError, UsageError

# The base class of each package's user-facing errors (`auv-sitl run` reads missions and
# parameter files with the autopilot's readers; event files and endpoints with the contract's).
USER_ERRORS: tuple[type[Exception], ...] = (SitlError, AutopilotError, ContractError)


# The values numba's NUMBA_OPT takes (numba.core.config); sitl/plant/model.py sets 1 when it is
# unset. numba itself only warns about another value (a multi-line traceback text, per process)
# and compiles at -O3.
NUMBA_OPT_LEVELS = ("0", "1", "2", "3", "max")


def check_environment() -> None:
    """The environment variables auv-sitl documents, checked before anything imports or starts."""
    level = os.environ.get("NUMBA_OPT")
    if level is not None and level not in NUMBA_OPT_LEVELS:
        raise UsageError(f"environment NUMBA_OPT={level!r}: numba takes {', '.join(NUMBA_OPT_LEVELS)} "
                         "(unset: auv-sitl compiles its kernels at 1)")


def _autopilot(autopilot_args: Sequence[str]) -> int:
    """``auv-sitl autopilot ...`` runs the autopilot process (``python -m autopilot``) with every
    argument after ``autopilot`` as given (``--help`` included: it is the autopilot's)."""
    os.execv(sys.executable, [sys.executable, "-m", "autopilot", *autopilot_args])
    return 0  # not reached


# Each subcommand and the module whose ``add_parser`` mounts it, in the order ``--help`` lists them
# ("autopilot" is mounted here). A command line naming one imports that module alone: the
# others' imports (scipy.optimize, numba, Dask, the log tools: ≈ 1 s) would come before every
# run, the simulator process's own (``python -m sitl`` is ``auv-sitl sim``) included.
COMMANDS: tuple[tuple[str, str | None], ...] = (
    ("run", "sitl.harness.launcher"),
    ("missions", "sitl.harness.missions"),
    ("openloop", "sitl.harness.openloop"),
    ("campaign", "sitl.harness.campaign.cli"),
    ("sweep", "sitl.harness.sweep"),
    ("sim", "sitl.sim.simulate"),
    ("autopilot", None),
    ("bench", "sitl.harness.bench"),
    ("vehicle", "sitl.harness.vehicle_check"),
    ("info", "sitl.log.tools.info"),
    ("recover", "sitl.log.tools.recover"),
    ("export", "sitl.log.tools.export"),
    ("plot", "sitl.log.tools.plot"),
    ("replay", "sitl.log.tools.replay"),
    ("resim", "sitl.log.tools.resim"),
    ("logbench", "sitl.log.tools.bench"),
)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``auv-sitl`` parser with every subcommand, or only ``command``'s when it names one
    (what ``main`` builds for a command line that starts with it)."""
    parser = argparse.ArgumentParser(
        prog="auv-sitl",
        description="MAVLink SITL simulator and PID autopilot for torpedo-shaped AUVs (ETV, REMUS 100).",
    )
    parser.add_argument("--version", action=VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    known = [name for name, _ in COMMANDS]
    for name, module in COMMANDS:
        if command in known and name != command:
            continue
        if module is None:
            ap = sub.add_parser("autopilot", help="run the autopilot process (same as python -m autopilot)",
                                add_help=False)
            ap.add_argument("autopilot_args", nargs=argparse.REMAINDER)   # for the help text: main() hands them on
        else:
            importlib.import_module(module).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``auv-sitl ARGS``; with ``argv`` None, this process's own command line (it exits next)."""
    if argv is None:
        skip_exit_collections()
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["autopilot"]:   # argparse would take the autopilot's options (--help …) as its own
        return _autopilot(argv[1:])
    command = argv[0] if argv else None
    try:
        check_environment()
        args = build_parser(command).parse_args(argv)
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("auv-sitl: interrupted", file=sys.stderr)
        return 130
    except USER_ERRORS + (BrokenPipeError,) as e:  # user mistakes (one line, no traceback); the rest are bugs
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"auv-sitl {command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
