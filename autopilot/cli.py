"""``auv-autopilot`` / ``python -m autopilot``: the autopilot process.

    python -m autopilot --hil udp:127.0.0.1:4560 --mission FILE(.csv|.plan) --auto-arm \\
        --max-rpm R --fin-max-deg D [--truth] [--param-file FILE ...] [--param NAME=VALUE ...] [--gcs ENDPOINT ...]

Bad flags, files and parameters give one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import os
import sys
from pathlib import Path
import time
from typing import NoReturn, Sequence

from autopilot.errors import AutopilotError
from autopilot.hil.link import DEFAULT_HIL, HilSocket
from autopilot.mission.events import EventMission, load_event_file, with_duration
from autopilot.mission.plan import load_plan
from autopilot.mission.waypoints import MissionItem, MissionItemError, validate_mission
from autopilot.params import DEFAULT_SPECS, ParameterStore, load_param_file, parse_assignment
from auvlink.endpoints import Direction, EndpointError, parse_endpoint
from auvlink.errors import ContractError
from auvlink.ids import DEFAULT_GCS_ENDPOINTS as DEFAULT_ENDPOINTS
from auvlink.version import VersionAction
from auvlink.process import ParentWatch, survive_closed_output
from auvlink.signing import HIL_KEY_ENV, hil_key, read_key_file, signing_timestamp, write_new_key_file
from autopilot.gcs.codec import GcsPolicy, Unsigned

EXIT_USAGE = 2
PROG = "autopilot"                 # as `python -m autopilot` (the launcher reads "autopilot: error: ...")
CONSOLE_SCRIPT = "auv-autopilot"   # the installed console script calls itself by its name


def prog_name(argv0: str | None = None) -> str:
    """The name the process was started as: `auv-autopilot` for the console script, else `autopilot`."""
    return CONSOLE_SCRIPT if Path(sys.argv[0] if argv0 is None else argv0).name == CONSOLE_SCRIPT else PROG


class _UsageError(AutopilotError):
    """A bad flag (one line)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, no usage dump
        raise _UsageError(message)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value < 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return value


def _origin(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON in degrees") from None
    if not (-90.0 < lat < 90.0 and -180.0 <= lon <= 180.0):
        raise argparse.ArgumentTypeError(f"{text!r}: latitude or longitude out of range")
    return lat, lon


def _sysid(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a system id (1..255)") from None
    if not 1 <= value <= 255:
        raise argparse.ArgumentTypeError(f"{text!r} is not a system id (1..255)")
    return value


def gcs_policy(args: argparse.Namespace) -> GcsPolicy:
    """The GCS link's signing and allow-list from the flags (a new key file made first when asked)."""
    if args.gcs_new_key:
        if not args.gcs_key_file:
            raise _UsageError("--gcs-new-key needs --gcs-key-file FILE")
        write_new_key_file(args.gcs_key_file)
    key = read_key_file(args.gcs_key_file) if args.gcs_key_file else None
    if key is None and args.gcs_unsigned != Unsigned.REFUSE.value:
        raise _UsageError("--gcs-unsigned applies to a signed link: give --gcs-key-file")
    return GcsPolicy(key, Unsigned(args.gcs_unsigned), frozenset(args.gcs_allow_sysid) or None)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=prog_name(), description="auv-sitl PID autopilot (MAVLink HIL client)")
    p.add_argument("--version", action=VersionAction)
    p.add_argument("--hil", default=DEFAULT_HIL, help=f"simulator address (default {DEFAULT_HIL})")
    p.add_argument("--mission", metavar="FILE",
                   help="closed- or open-loop event file (CSV), or a QGroundControl .plan")
    p.add_argument("--auto-arm", action="store_true",
                   help="arm and start the mission on the first sensor frame")
    p.add_argument("--max-rpm", type=_positive, metavar="R", help="vehicle max rpm (MAX_RPM)")
    p.add_argument("--fin-max-deg", type=_positive, metavar="D",
                   help="vehicle max fin deflection, deg (FIN_MAX_DEG)")
    p.add_argument("--truth", action="store_true", help="estimate = simulator truth (EST_TRUTH=1)")
    p.add_argument("--param-file", action="append", default=[], metavar="FILE",
                   help="parameter file, NAME VALUE per line (MAVProxy 'param save' / ArduPilot .parm; "
                        "repeatable, applied in order, before --param)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="set a parameter (repeatable; wins over --param-file); see --list-params")
    p.add_argument("--duration", type=_positive, metavar="S",
                   help="mission length from t=0, s (overrides the file's duration_s)")
    p.add_argument("--origin", type=_origin, metavar="LAT,LON",
                   help="geodetic origin of NED (default: first GPS fix)")
    p.add_argument("--startup-timeout", type=_non_negative, default=60.0, metavar="S",
                   help="exit 4 if no simulator frame within S wall seconds (0 = wait forever)")
    p.add_argument("--gcs", action="append", metavar="ENDPOINT",
                   help="ground-control endpoint udpout:HOST:PORT or udpin:HOST:PORT (repeatable; "
                        f"default {' and '.join(DEFAULT_ENDPOINTS)}; 'none' disables)")
    p.add_argument("--gcs-key-file", metavar="FILE",
                   help="sign the GCS link with this key file (mode 0600, one line: the passphrase; MAVProxy: "
                        "'signing key PASSPHRASE'); default: unsigned, with a notice")
    p.add_argument("--gcs-new-key", action="store_true",
                   help="create --gcs-key-file with a new random passphrase first (refuses to overwrite)")
    p.add_argument("--gcs-unsigned", choices=[u.value for u in Unsigned], default=Unsigned.REFUSE.value,
                   help="with --gcs-key-file: unsigned messages refused (default), or only reads answered "
                        "(telemetry, parameter and mission reads; no commands, parameter sets or uploads)")
    p.add_argument("--gcs-allow-sysid", action="append", type=_sysid, default=[], metavar="ID",
                   help="listen only to ground stations with this MAVLink system id (repeatable; default any)")
    p.add_argument("--hil-key-file", metavar="FILE",
                   help=f"sign the HIL link with this key file (mode 0600, one line: the passphrase; default: "
                        f"the passphrase in ${HIL_KEY_ENV}; neither: unsigned, with a warning)")
    p.add_argument("--speed", type=_positive, default=1.0, metavar="F",
                   help="the simulator's real-time factor: LINK_TIMEOUT_S is simulated seconds, LINK_TIMEOUT_S/F "
                        "wall seconds (default 1: lockstep or ×1)")
    p.add_argument("--parent-pid", type=int, default=None, metavar="PID",
                   help="disarm, tell the GCS and exit 5 when process PID is no longer this process's parent "
                        "(the launcher's own pid: a killed launcher)")
    p.add_argument("--list-params", action="store_true", help="print the parameter table and exit")
    return p


def gcs_endpoints(values: Sequence[str] | None) -> tuple[str, ...]:
    """The --gcs values (checked), the defaults when none given, () for 'none'."""
    if not values:
        return tuple(DEFAULT_ENDPOINTS)
    if any(v.strip().lower() == "none" for v in values):
        if len(values) > 1:
            raise _UsageError("--gcs none cannot be combined with other --gcs endpoints")
        return ()
    for v in values:
        try:
            parse_endpoint(v, flag="--gcs")
        except EndpointError as exc:   # its message names the flag and the text
            raise _UsageError(str(exc)) from None
    return tuple(values)


def gcs_notice(endpoints: Sequence[str], policy: GcsPolicy) -> str:
    """The one line said about an unsigned GCS link ('' when signed): a notice on the loopback, a
    warning beyond it."""
    if policy.secret_key is not None:
        return ""
    remote = [e for e in endpoints if not ipaddress.IPv4Address(parse_endpoint(e, flag="--gcs").host).is_loopback]
    if remote:
        return (f"warning: the GCS link is unsigned and reachable beyond this machine ({', '.join(remote)}): anyone "
                f"who can send to it can command the vehicle; sign it (--gcs-key-file, docs/ground_control.md)")
    return ("notice: the GCS link is unsigned (loopback only): any local process can command the vehicle; "
            "sign it with --gcs-key-file (docs/ground_control.md \"Signing\")")


def configure(argv: Sequence[str]) -> tuple[argparse.Namespace, ParameterStore, EventMission | None,
                                             tuple[MissionItem, ...]]:
    """Parse flags into (args, parameter store, event mission, waypoint items); raises
    an AutopilotError with one line."""
    args = build_parser().parse_args(list(argv))
    args.hil = parse_endpoint(args.hil, Direction.SEND, flag="--hil")
    args.gcs = gcs_endpoints(args.gcs)
    args.hil_key = hil_key(args.hil_key_file, os.environ)
    args.gcs_policy = gcs_policy(args)
    overrides: dict[str, float] = {}
    for path in args.param_file:
        overrides.update(load_param_file(path, DEFAULT_SPECS))
    for text in args.param:
        name, value = parse_assignment(text)
        overrides[name] = value
    for flag, name, value in (("--max-rpm", "MAX_RPM", args.max_rpm), ("--fin-max-deg", "FIN_MAX_DEG", args.fin_max_deg)):
        if value is None:
            continue
        if name in overrides and not math.isclose(overrides[name], value, rel_tol=1e-6):
            raise _UsageError(f"{flag} {value:g} conflicts with {name} = {overrides[name]:g} from --param-file/--param "
                              f"(give the vehicle's value once)")
        overrides[name] = value
    if args.truth:
        overrides["EST_TRUTH"] = 1.0
    params = ParameterStore(DEFAULT_SPECS, overrides)
    mission = None
    items: tuple[MissionItem, ...] = ()
    if args.mission and args.mission.lower().endswith(".plan"):
        plan = load_plan(args.mission)
        try:
            items = validate_mission(plan.items)
        except MissionItemError as exc:
            raise _UsageError(f"{args.mission}: mission.items[{exc.seq}]: {exc.reason}") from None
        if not items:
            raise _UsageError(f"{args.mission}: the plan has no mission items")
        if args.duration is not None:
            raise _UsageError("--duration applies to event files, not .plan missions")
    elif args.mission:
        mission = load_event_file(args.mission, max_rpm=params.get("MAX_RPM"),
                                  fin_max_deg=params.get("FIN_MAX_DEG"))
        if args.duration is not None:
            mission = with_duration(mission, args.duration)
    elif args.auto_arm:
        raise _UsageError("--auto-arm needs --mission FILE")
    return args, params, mission, items


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    from autopilot.app import EXIT_SIGINT, Vehicle, run

    try:
        args, params, mission, items = configure(sys.argv[1:] if argv is None else argv)
    except (AutopilotError, ContractError) as exc:  # a user's mistake (one line); anything else is a bug
        print(f"{prog_name()}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return EXIT_SIGINT
    if args.list_params:
        try:
            for name in params.names:
                s = params.spec(name)
                print(f"{name:16s} {params.get(name):<12g} [{s.min:g}, {s.max:g}] {s.unit:12s} "
                      f"{s.description}")
            sys.stdout.flush()
        except BrokenPipeError:
            sys.stdout = None  # reader went away (| head)
        return 0
    if args.parent_pid is not None:
        survive_closed_output()   # the launcher's pipe may close under us: still disarm and tell the GCS
    try:
        link = HilSocket(args.hil)
    except (EndpointError, OSError) as exc:
        print(f"{prog_name()}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    vehicle = Vehicle(params, mission, auto_arm=args.auto_arm, origin=args.origin, waypoints=items)
    if args.hil_key is not None:
        vehicle.sign_hil(args.hil_key, signing_timestamp(time.time()))
    else:
        print(f"{PROG}: warning: the HIL link is unsigned (no --hil-key-file, no ${HIL_KEY_ENV}): it takes "
              f"frames from whatever answers on the simulator's address (docs/hil.md \"Signing\")",
              file=sys.stderr, flush=True)
    gcs_links = []
    try:
        if args.gcs:
            from autopilot.gcs import GcsLink
            try:
                gcs_links.append(GcsLink(vehicle, args.gcs, policy=args.gcs_policy,
                                         signing_timestamp=signing_timestamp(time.time())))
            except (EndpointError, OSError) as exc:
                print(f"{prog_name()}: error: --gcs: {exc}", file=sys.stderr)
                return EXIT_USAGE
            notice = gcs_notice(args.gcs, args.gcs_policy)
            if notice:
                print(f"{PROG}: {notice}", file=sys.stderr, flush=True)
        return run(vehicle, link, startup_timeout_s=args.startup_timeout, gcs=gcs_links, speed=args.speed,
                   parent=ParentWatch(args.parent_pid))
    except KeyboardInterrupt:
        return EXIT_SIGINT
    finally:
        for g in gcs_links:
            g.close()
        link.close()


if __name__ == "__main__":
    raise SystemExit(main())
