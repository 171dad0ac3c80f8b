"""The open-loop runner (paper §4.3, Table 1): an event file drives RPM and fins, no feedback.

``auv-sitl openloop FILE.csv [--vehicle etv] [--duration S] [--out PATH]`` simulates in-process
(no MAVLink), and writes the trajectory CSV, a PNG like the paper's Fig. 8, and the MCAP log.
Event-file directives (comment lines) set defaults the flags override:
``# duration_s = 500``, ``# initial_depth_m = 200``, ``# initial_speed_m_s = 2``,
``# initial_heading_deg = 0``.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from auvlink import mixing
from sitl.errors import UsageError, user_path
from sitl.plant import dynamics, state
from sitl.plant.environment import Environment
from sitl.plant.equilibrium import surface_start
from sitl.harness.missions import resolve_mission
from sitl.harness.eventfile import OpenLoopSchedule, load_open_loop, read_directives
from sitl.plant.params import FORMULATIONS, VehicleParams, load_vehicle, with_fin_model, with_formulation
from sitl.harness.trajectory_files import CSV_COLUMNS, TrajectoryArrays, write_in_background

if TYPE_CHECKING:
    from sitl.log.writer import RunLog

@dataclass(frozen=True)
class OpenLoopResult:
    t_s: np.ndarray            # (n,)
    x: np.ndarray              # (n, 13)
    u_applied: np.ndarray      # (n, 5)
    status: str                # "completed" or the reason the run stopped early
    euler_rad: np.ndarray | None = None  # (n, 3) `state.euler_rad` of each x, when already known

    @cached_property
    def euler_deg(self) -> np.ndarray:
        e = self.euler_rad if self.euler_rad is not None else state.euler_rad(self.x)
        return np.degrees(e)

    @property
    def arrays(self) -> TrajectoryArrays:
        """The arrays the CSV and the figure are drawn from (`sitl.harness.trajectory_files`)."""
        return TrajectoryArrays(self.t_s, self.x, self.euler_deg, self.u_applied)


def commanded_inputs(schedule: OpenLoopSchedule, n_steps: int, dt_s: float) -> np.ndarray:
    """(n_steps + 1, 5): the commanded u (RPM, four fins in rad, unclipped) of the event in force
    at each t_k = k·dt_s (`OpenLoopSchedule.at`), the fins through the contract's mixing."""
    per_event = np.array([[ev.rpm, *mixing.mix(ev.rudder_rad, ev.elevator_rad, ev.roll_rad)]
                          for ev in schedule.events], dtype=float)
    times = np.array([ev.t_s for ev in schedule.events], dtype=float)
    index = np.searchsorted(times, np.arange(n_steps + 1) * dt_s, side="right") - 1  # bisect_right − 1
    return per_event[np.maximum(index, 0)]


def integrate(schedule: OpenLoopSchedule, params: VehicleParams, env: Environment, x0: np.ndarray,
              duration_s: float, dt_s: float = 0.1) -> tuple[OpenLoopResult, dynamics.Trajectory, np.ndarray]:
    """Run the schedule for ``duration_s`` in one compiled call (`dynamics.trajectory`): the
    result, the kernel's trajectory (derivatives and wrenches, for the log) and the commanded
    inputs. Stops early, without the bad state, if the state becomes non-finite."""
    n = int(round(duration_s / dt_s))
    commanded = commanded_inputs(schedule, n, dt_s)
    traj = dynamics.trajectory(x0, commanded, dt_s, params, env)
    records = len(traj.x)
    t_s = np.arange(records) * dt_s
    euler_rad = state.euler_rad(traj.x)
    status = f"non-finite state at t = {t_s[-1] + dt_s:.1f} s" if traj.diverged else "completed"
    return OpenLoopResult(t_s, traj.x, traj.u_applied, status, euler_rad), traj, commanded


def simulate(schedule: OpenLoopSchedule, params: VehicleParams, env: Environment, x0: np.ndarray,
             duration_s: float, dt_s: float = 0.1, log: RunLog | None = None) -> OpenLoopResult:
    """`integrate`, then each step logged when ``log`` is given."""
    res, traj, commanded = integrate(schedule, params, env, x0, duration_s, dt_s)
    if log is not None:
        assert res.euler_rad is not None
        _log_records(log, traj, commanded, res.t_s, res.euler_rad, env)
    return res


def _log_records(log: RunLog, traj: dynamics.Trajectory, commanded: np.ndarray, t_s: np.ndarray,
                 euler_rad: np.ndarray, env: Environment) -> None:
    """Each record's /sim/state (with /tf and the track), /sim/forces and /sim/actuators, in one
    batch (`RunLog.log_trajectory`)."""
    lat, lon, _alt = env.ned_to_geodetic(traj.x[:, state.POS], rows=True)
    log.log_trajectory(t_s, traj.x, traj.x_dot[:, 7:13], euler_rad, traj.x[:, 2], lat, lon,
                       state.vel_ned(traj.x), traj.tau, commanded[:len(t_s)], traj.u_applied)


def trajectory_stats(res: OpenLoopResult) -> dict[str, float]:
    """Numbers the paper reports for Fig. 8: position, depth and heading change, roll range, speed."""
    e = res.euler_deg
    yaw = np.degrees(np.unwrap(np.radians(e[:, 2])))
    speed = np.linalg.norm(res.x[:, state.VEL], axis=1)
    return {
        "duration_s": float(res.t_s[-1]),
        "final_north_m": float(res.x[-1, 0]),
        "final_east_m": float(res.x[-1, 1]),
        "final_depth_m": float(res.x[-1, 2]),
        "depth_change_m": float(res.x[-1, 2] - res.x[0, 2]),
        "heading_change_deg": float(yaw[-1] - yaw[0]),
        "roll_min_deg": float(e[:, 0].min()),
        "roll_max_deg": float(e[:, 0].max()),
        "pitch_min_deg": float(e[:, 1].min()),
        "pitch_max_deg": float(e[:, 1].max()),
        "mean_speed_m_s": float(speed.mean()),
    }


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("openloop", help="simulate an open-loop event file (paper Table 1) in-process",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="event file, header t,rpm,rudder_deg,elevator_deg[,roll_deg], or a shipped "
                                "mission's name (auv-sitl missions)")
    p.add_argument("--vehicle", default="etv", help="shipped vehicle name or a vehicle TOML path (default etv)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the file's duration_s, else last event + 60 s)")
    p.add_argument("--dt", type=float, default=0.1, help="physics step, s (default 0.1, as the paper)")
    p.add_argument("--depth", type=float, help="initial depth, m (default: file directive, else 20)")
    p.add_argument("--speed", type=float, help="initial surge speed, m/s (default: file directive, else 0)")
    p.add_argument("--heading", type=float, help="initial heading, deg (default: file directive, else 0)")
    p.add_argument("--formulation", choices=tuple(FORMULATIONS), help="consistent (default: the vehicle file's fins, "
                   "C_A with the Munk moments) or paper (Eq. 7-8 lift, alpha = delta, the paper's Coriolis without "
                   "the Munk moments): docs/physics.md; --fin-model/--fin-inflow override its fins")
    p.add_argument("--fin-model", choices=("conventional", "paper"), help="override the vehicle's fin lift model")
    p.add_argument("--fin-inflow", choices=("local", "deflection"), help="override the vehicle's fin inflow model")
    p.add_argument("--out", help="trajectory CSV path (default logs/openloop_<file>_<vehicle>.csv); "
                                 "the PNG and MCAP log are written beside it")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    p.set_defaults(func=run)
    return p


@dataclass(frozen=True)
class OpenLoopOutcome:
    """What ``run_openloop`` returns: the trajectory, its numbers and where they were written."""

    file: str                   # the event file
    vehicle: str                # the vehicle's name
    lift_model: str
    inflow: str
    result: OpenLoopResult
    stats: dict[str, float]     # trajectory_stats
    csv_path: Path
    png_path: Path | None       # None without a plot
    log_path: Path

    @property
    def passed(self) -> bool:
        return self.result.status == "completed"

    @property
    def exit_code(self) -> int:
        """``auv-sitl openloop``'s exit code: 0, or 3 when the run stopped early."""
        return 0 if self.passed else 3

    def summary(self) -> str:
        """The summary as ``auv-sitl openloop`` prints it."""
        s = self.stats
        return "\n".join([
            f"open loop: {self.file} on {self.vehicle} ({self.lift_model} lift, {self.inflow} inflow), "
            f"{s['duration_s']:.1f} s simulated, {self.result.status}",
            f"  final position   N {s['final_north_m']:.1f} m  E {s['final_east_m']:.1f} m  depth {s['final_depth_m']:.1f} m",
            f"  depth change     {s['depth_change_m']:+.1f} m",
            f"  heading change   {s['heading_change_deg']:+.1f}°",
            f"  roll range       {s['roll_min_deg']:+.1f}° .. {s['roll_max_deg']:+.1f}°",
            f"  pitch range      {s['pitch_min_deg']:+.1f}° .. {s['pitch_max_deg']:+.1f}°",
            f"  mean speed       {s['mean_speed_m_s']:.2f} m/s",
            f"  trajectory {self.csv_path}" + (f", figure {self.png_path}" if self.png_path else "")
            + f", log {self.log_path}"])


def start_state(path: Path, schedule: OpenLoopSchedule, duration_s: float | None, dt_s: float, depth_m: float | None,
           speed_m_s: float | None, heading_deg: float | None) -> tuple[float, np.ndarray]:
    """(duration, initial state): the arguments, else the file's directives, else the defaults; checked."""
    directives = read_directives(path)
    duration = duration_s if duration_s is not None else directives.get("duration_s", schedule.last_time_s + 60.0)
    depth = depth_m if depth_m is not None else directives.get("initial_depth_m", 20.0)
    speed = speed_m_s if speed_m_s is not None else directives.get("initial_speed_m_s", 0.0)
    heading = heading_deg if heading_deg is not None else directives.get("initial_heading_deg", 0.0)
    for flag, v, ok, what in (("--duration", duration, duration > 0, "> 0 s"), ("--dt", dt_s, 1e-4 <= dt_s <= 10, "within 0.0001..10 s"),
                              ("--depth", depth, depth >= 0, ">= 0 m"), ("--speed", speed, abs(speed) <= 10, "within ±10 m/s"),
                              ("--heading", heading, True, "")):
        if not math.isfinite(v) or not ok:
            raise UsageError(f"{flag} {v:g}: must be {what or 'finite'}")
    x0 = state.make_state(pos_ned_m=(0.0, 0.0, depth), euler_rad=(0.0, 0.0, math.radians(heading)),
                          v_body_m_s=(speed, 0.0, 0.0))
    return duration, x0


def run_openloop(file: str | Path, *, vehicle: str = "etv", duration_s: float | None = None, dt_s: float = 0.1,
                 depth_m: float | None = None, speed_m_s: float | None = None, heading_deg: float | None = None,
                 fin_model: str | None = None, fin_inflow: str | None = None, out: str | Path | None = None,
                 plot: bool = True, formulation: str | None = None) -> OpenLoopOutcome:
    """Simulate an open-loop event file in-process; writes the trajectory CSV (``out``, default
    logs/openloop_<file>_<vehicle>.csv), the MCAP log and (``plot``) the PNG beside it.

    ``None`` takes the file's directive, else the default (duration: last event + 60 s; depth
    20 m; speed 0 m/s; heading 0°). Bad input raises a one-line `sitl.errors.SitlError` (or, for the event file, `auvlink.errors.ContractError`)."""
    from sitl.log.writer import RunLog

    path = resolve_mission(file)
    params = load_vehicle(vehicle)
    if formulation:
        params = with_formulation(params, formulation)
    if fin_model or fin_inflow:
        params = with_fin_model(params, fin_model, fin_inflow)
    schedule = load_open_loop(path, params)
    duration, x0 = start_state(path, schedule, duration_s, dt_s, depth_m, speed_m_s, heading_deg)
    x0 = surface_start(params, x0)   # a start at rest at depth 0 floats at its waterline
    env = Environment()

    csv_path = Path(out) if out else Path("logs") / f"openloop_{Path(file).stem}_{params.name}.csv"
    with user_path(csv_path.parent, "create the output directory"):
        csv_path.parent.mkdir(parents=True, exist_ok=True)
    mcap_path, png_path = csv_path.with_suffix(".mcap"), csv_path.with_suffix(".png")
    metadata = {"sitl.run": {
        "mode": "openloop", "vehicle": params.name, "vehicle_source": params.source,
        "fin_lift_model": params.fin_aero.lift_model, "fin_inflow": params.fin_aero.inflow,
        "munk_moments": json.dumps(params.munk_moments),
        "dt_s": json.dumps(dt_s), "duration_s": json.dumps(duration), "seed": "0",
        "environment": json.dumps(env.to_dict(), sort_keys=True),
        "initial_state": json.dumps([float(v) for v in x0]),
        "initial_actuators": json.dumps([0.0] * state.NU_INPUT),
        "event_file": str(file),
    }}
    attachments = [(f"vehicle/{params.name}.toml", "application/toml", params.source_text.encode()),
                   (f"mission/{path.name}", "text/csv", path.read_bytes())]
    log = RunLog(mcap_path, metadata=metadata, attachments=attachments, vehicle=params)
    try:
        res, traj, commanded = integrate(schedule, params, env, x0, duration, dt_s)
        with write_in_background(res.arrays, csv_path, png_path if plot else None,
                                 f"{params.name} open loop, {Path(file).name}"):
            assert res.euler_rad is not None
            _log_records(log, traj, commanded, res.t_s, res.euler_rad, env)
            stats = trajectory_stats(res)
            log.close({"status": res.status, "steps": str(len(res.t_s) - 1), **{k: repr(v) for k, v in stats.items()}})
    except BaseException:
        if not log.closed:
            log.close({"status": "interrupted"})
        raise
    return OpenLoopOutcome(str(file), params.name, params.fin_aero.lift_model, params.fin_aero.inflow, res, stats,
                           csv_path, png_path if plot else None, mcap_path)


def run(args: argparse.Namespace) -> int:
    """``auv-sitl openloop``: simulate, print the summary; the exit code."""
    o = run_openloop(args.file, vehicle=args.vehicle, duration_s=args.duration, dt_s=args.dt, depth_m=args.depth,
                     speed_m_s=args.speed, heading_deg=args.heading, fin_model=args.fin_model,
                     fin_inflow=args.fin_inflow, out=args.out, plot=not args.no_plot, formulation=args.formulation)
    print(o.summary())
    return o.exit_code
