"""What ``auv-sitl run`` checks before anything flies, beyond what each file's reader checks.

Each check raises a one-line `sitl.errors.UsageError` naming the file, line, field or flag (the
CLI prints it and exits 2) or returns warnings to print; none starts a process or writes a file:

- the mission file's own checks (``# check: NAME = VALUE``) by name, with the nearest known one;
- the start a mission file asks for (``# initial_depth_m`` …) as simulator flags, unless the
  command line gives them;
- the simulator's command line parsed and its environment and start built exactly as the
  simulator will (ranges: `sitl.plant.environment`, a start below the surface);
- autopilot parameters that the launcher sets from the vehicle (``MAX_RPM``, ``FIN_MAX_DEG``:
  the HIL scaling) given with another value in a parameter file or ``--param``: a conflict;
- a ``.plan``'s positions within `autopilot.mission.waypoints.MAX_RANGE_M` of the simulator's
  start, and its ``cruiseSpeed`` beside the speed the autopilot will fly (a warning);
- every output path (``--log``, ``--summary-json``) writable.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from typing import TYPE_CHECKING

from auvlink.eventfile import nearest
from sitl.errors import UsageError, user_path

if TYPE_CHECKING:   # the plant imports numba: `auv-sitl run` checks its output paths before that loads
    from sitl.plant.environment import Environment
    from sitl.plant.params import VehicleParams

#: autopilot parameters the launcher sets from the vehicle file (flag, what the vehicle says)
VEHICLE_SET_PARAMS = ("MAX_RPM", "FIN_MAX_DEG")


def check_file_checks(path: str, checks: Mapping[str, float], lines: Mapping[str, int]) -> None:
    """Every ``# check:`` of a mission file is one the report knows (docs/missions.md)."""
    from sitl.harness.mission_report import DEFAULT_CHECKS

    for name in checks:
        if name not in DEFAULT_CHECKS:
            where = f"{path}:{lines[name]}" if name in lines else path
            raise UsageError(f"{where}: unknown check '{name}'{nearest(name, list(DEFAULT_CHECKS))}; "
                             f"known: {', '.join(DEFAULT_CHECKS)}")


def start_flags(file_start: Mapping[str, float], start_ned: str | None, start_euler_deg: str | None,
                ) -> dict[str, str]:
    """The simulator's start flags: the command line's, else what the mission file asks for
    (``# initial_depth_m``, ``# initial_heading_deg``, ``# initial_speed_m_s``), else none."""
    out: dict[str, str] = {}
    if start_ned is not None:
        out["--start-ned"] = start_ned
    elif "initial_depth_m" in file_start:
        out["--start-ned"] = f"0,0,{file_start['initial_depth_m']!r}"
    if start_euler_deg is not None:
        out["--start-euler-deg"] = start_euler_deg
    elif "initial_heading_deg" in file_start:
        out["--start-euler-deg"] = f"0,0,{file_start['initial_heading_deg']!r}"
    if "initial_speed_m_s" in file_start:
        out["--start-speed"] = repr(file_start["initial_speed_m_s"])
    return out


def simulator_world(sim_argv: Sequence[str]) -> tuple[Environment, tuple[float, float, float]]:
    """(environment, start N,E,D m) from the simulator's own flags, built by its own functions:
    whatever it would refuse is refused here, before it starts."""
    from sitl.sim import simulate

    parser = argparse.ArgumentParser(prog=simulate.PROG, add_help=False)
    simulate.add_arguments(parser)
    args, _ = parser.parse_known_args(list(sim_argv))
    env = simulate.build_environment(args)
    x0 = simulate.build_initial_state(args)
    if not env.seafloor_depth_m > float(x0[2]):
        raise UsageError(f"--start-ned {args.start_ned}: the start is below the seafloor at {env.seafloor_depth_m:g} m "
                         "(--seafloor-m)")
    return env, (float(x0[0]), float(x0[1]), float(x0[2]))


#: the longest run ``auv-sitl run`` flies, s (as ``# duration_s`` allows: about 116 days)
MAX_DURATION_S = 1e7


def check_timing(duration_s: float, max_duration_s: float, dt_s: float, speed: float | None) -> None:
    """The mission length (``--duration``, ``--max-duration``), physics step and pace as the
    simulator would take them."""
    from sitl.sim.runner import RunConfig

    for flag, value in (("--duration", duration_s), ("--max-duration", max_duration_s)):
        if not (math.isfinite(value) and 0.0 < value <= MAX_DURATION_S):
            raise UsageError(f"{flag} {value:g}: must be > 0 and <= {MAX_DURATION_S:g} s")
    try:
        RunConfig(dt_s=dt_s, duration_s=duration_s, speed=1.0 if speed is None else speed)
    except ValueError as exc:
        name, _, rest = str(exc).partition(" = ")
        raise UsageError(f"{ {'dt_s': '--dt', 'speed': '--speed'}.get(name, name)} {rest}") from None


def param_conflicts(vehicle: VehicleParams, param_files: Sequence[Path], params: Mapping[str, float]) -> None:
    """A parameter file or ``--param`` giving ``MAX_RPM``/``FIN_MAX_DEG`` another value than the
    vehicle's: the launcher hands the vehicle's values to the autopilot (the HIL scaling must
    match the simulator's), so the other value would be silently overridden."""
    from autopilot.params import DEFAULT_SPECS, load_param_file

    own = {"MAX_RPM": float(vehicle.propeller.max_rpm),
           "FIN_MAX_DEG": math.degrees(min(f.max_deflection_rad for f in vehicle.fins))}
    sources: list[tuple[str, Mapping[str, float]]] = [(str(f), load_param_file(str(f), DEFAULT_SPECS))
                                                      for f in param_files]
    sources.append(("--param", params))
    for where, values in sources:
        for name in VEHICLE_SET_PARAMS:
            if name in values and not math.isclose(float(values[name]), own[name], rel_tol=1e-6):
                given = f"--param {name}={values[name]:g}" if where == "--param" else f"{where}: {name} {values[name]:g}"
                raise UsageError(f"{given} conflicts with the vehicle ({vehicle.source}): {name} = {own[name]:g}, "
                                 f"which the launcher gives the autopilot (the HIL scaling); change the vehicle "
                                 f"file or drop {name}")


def plan_checks(path: str, env: Environment, start_ned_m: tuple[float, float, float],
                ap_params: Mapping[str, float]) -> list[str]:
    """A ``.plan``'s positions near the simulator's start (an error beyond `MAX_RANGE_M`); the
    warning lines to print (a ``cruiseSpeed`` that is not what will be flown)."""
    from autopilot.mission.plan import load_plan
    from autopilot.mission.waypoints import MAV_CMD_DO_CHANGE_SPEED, MAX_RANGE_M, distance_m, item_target_ned
    from autopilot.params import DEFAULT_SPECS

    plan = load_plan(path)
    lat0, lon0, _ = env.ned_to_geodetic(start_ned_m)
    for it in plan.items:
        if item_target_ned(it, lat0, lon0) is not None and distance_m(it.lat_deg, it.lon_deg, lat0, lon0) > MAX_RANGE_M:
            far_km = distance_m(it.lat_deg, it.lon_deg, lat0, lon0) / 1000.0
            raise UsageError(f"{path}: item {it.seq}: {far_km:.0f} km from the simulator's start "
                             f"({lat0:.5f}, {lon0:.5f}; --origin, --start-ned), beyond {MAX_RANGE_M / 1000.0:g} km")
    if plan.cruise_speed_m_s is None or any(it.command == MAV_CMD_DO_CHANGE_SPEED for it in plan.items):
        return []
    default = {s.name: s.default for s in DEFAULT_SPECS}
    rpm = ap_params.get("CRUISE_RPM", default["CRUISE_RPM"])
    speed = rpm * ap_params.get("SPD_PER_RPM", default["SPD_PER_RPM"])
    if math.isclose(speed, plan.cruise_speed_m_s, rel_tol=0.02):
        return []
    return [f"{path}: mission.cruiseSpeed {plan.cruise_speed_m_s:g} m/s is QGroundControl's planning speed, not "
            f"flown: the vehicle cruises at CRUISE_RPM {rpm:g} ≈ {speed:.2g} m/s (add a Change Speed item to fly "
            f"{plan.cruise_speed_m_s:g} m/s)"]


def check_output(path: str | Path | None, flag: str, make_parent: bool = False) -> None:
    """An output path that can be written, tried by opening it for appending (a file that did not
    exist is removed again); with ``make_parent`` its directory is created first."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{flag} {p}: is a directory")
    if make_parent:
        with user_path(p.parent, f"create the {flag} directory"):
            p.parent.mkdir(parents=True, exist_ok=True)
    elif not p.parent.is_dir():
        raise UsageError(f"{flag} {p}: no such directory {p.parent}")
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise UsageError(f"{flag} {p}: cannot write: {exc.strerror or exc}") from None
    if not existed:
        p.unlink()
