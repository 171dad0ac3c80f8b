"""``auv-sitl sweep FILE.csv --draws N --scale NAME=DIST``: one open-loop experiment on N vehicles at once.

A sensitivity study of the vehicle alone (no autopilot, no MAVLink): the open-loop event file's
commanded inputs (as ``auv-sitl openloop``) drive N copies of the vehicle, each with its named
coefficients scaled by factors drawn from a seeded generator (``numpy.random.default_rng(seed)``),
e.g. the paper's Fig. 8 over 10⁴ draws of its uncertain coefficients. Each copy is a vehicle file
like any other (`sitl.harness.coefficients`, the vehicle loader's validation), and all of them
are stepped in one compiled call, `model.batch_trajectory_kernel`: numba's threads over the
single-vehicle `trajectory_kernel`, so each trajectory is exactly the one `dynamics.trajectory`
gives for that vehicle (tests/campaign/test_sweep.py).

``--scale`` takes ``NAME=normal:MEAN,STD``, ``NAME=uniform:LOW,HIGH`` or ``NAME=FACTOR``
(repeatable; names as in docs/campaigns.md, e.g. ``damping.quadratic[4][4]``). Writes a CSV with
one row per draw (its factors and the trajectory's numbers) and prints the spread of each.
"""

from __future__ import annotations

import argparse
import copy
import csv
import math
import re
import time  # CPU time of the compiled call (the wall clock is sitl.clock's)
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sitl import clock
from sitl.errors import UsageError, user_path
from sitl.harness.coefficients import CoefficientError, check_coefficient, scale_table, toml_text, vehicle_table
from sitl.harness.eventfile import load_open_loop
from sitl.harness.missions import resolve_mission
from sitl.harness.openloop import commanded_inputs, start_state
from sitl.plant.equilibrium import surface_start
from sitl.plant import actuators, frames, model
from sitl.plant.environment import Environment
from sitl.plant.packing import vehicle_arrays, vehicle_kernel_args, water_kernel_args
from sitl.plant.params import VehicleParams, load_vehicle, load_vehicle_text

_SCALE_RE = re.compile(r"^(?P<name>[^=]+)=(?:(?P<dist>normal|uniform):(?P<a>[^,]+),(?P<b>.+)|(?P<value>.+))$")
# the fields of `packing.Vehicle`'s groups that every vehicle of a sweep shares (and the contact group)
SHARED = {"masses": ("munk_moments",), "fins": ("cl", "cd", "local_inflow", "paper_lift"),
          "propeller": ("rpm_grid", "speed_grid_m_s")}


@dataclass(frozen=True)
class Scale:
    """A coefficient's scale factor: a fixed ``value`` or a distribution (normal: mean, std; uniform: low, high)."""

    name: str
    distribution: str          # "fixed", "normal" or "uniform"
    a: float
    b: float = 0.0

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        if self.distribution == "fixed":
            return np.full(n, self.a)
        return rng.normal(self.a, self.b, n) if self.distribution == "normal" else rng.uniform(self.a, self.b, n)


def parse_scale(text: str) -> Scale:
    """``NAME=normal:MEAN,STD``, ``NAME=uniform:LOW,HIGH`` or ``NAME=FACTOR``; UsageError naming the flag."""
    m = _SCALE_RE.match(text.strip())
    try:
        if not m:
            raise ValueError
        if m["dist"]:
            a, b = float(m["a"]), float(m["b"])
            if not (math.isfinite(a) and math.isfinite(b)) or (m["dist"] == "normal" and b < 0) or \
                    (m["dist"] == "uniform" and b < a):
                raise ValueError
            return Scale(m["name"].strip(), m["dist"], a, b)
        value = float(m["value"])
        if not math.isfinite(value):
            raise ValueError
        return Scale(m["name"].strip(), "fixed", value)
    except ValueError:
        raise UsageError(f"--scale '{text}': expected NAME=normal:MEAN,STD, NAME=uniform:LOW,HIGH (LOW <= HIGH) "
                         f"or NAME=FACTOR") from None


def draw_factors(scales: list[Scale], draws: int, seed: int) -> np.ndarray:
    """(draws, len(scales)): the factors, drawn scale by scale from ``default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    return np.column_stack([s.draw(rng, draws) for s in scales]) if scales else np.ones((draws, 0))


def scaled_vehicles(vehicle: str, names: list[str], factors: np.ndarray) -> list[VehicleParams]:
    """One validated vehicle per row of ``factors`` (its coefficients ``names`` scaled)."""
    base = vehicle_table(vehicle)
    out = []
    for row in factors:
        table = scale_table(copy.deepcopy(base), dict(zip(names, row.tolist())))
        out.append(load_vehicle_text(toml_text(table), f"{vehicle} (scaled)"))
    return out


def batched_vehicle(vehicles: list[VehicleParams]) -> tuple[tuple, ...]:
    """The kernel's groups (`packing.Vehicle`: masses, hydrostatics, fins, propeller, damping,
    contact) with a leading axis of len(vehicles) on each per-vehicle field; the fields in
    ``SHARED`` are the first vehicle's, and a draw that changes one is refused (UsageError)."""
    packed = [vehicle_kernel_args(v) for v in vehicles]
    named = vehicle_arrays(vehicles[0])
    out = []
    for g, group in enumerate(named._fields):
        fields = []
        for f, field_name in enumerate(getattr(named, group)._fields):
            value = packed[0][g][f]
            if group == "contact" or field_name in SHARED.get(group, ()):
                if any(not np.array_equal(p[g][f], value) for p in packed[1:]):
                    raise UsageError(f"--scale: the draws change {group}.{field_name}, which the sweep's vehicles share")
                fields.append(value)
            else:
                fields.append(np.ascontiguousarray(np.array([p[g][f] for p in packed], dtype=float)))
        out.append(tuple(fields))
    return tuple(out)


def shared_actuators(vehicles: list[VehicleParams]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The actuators' (limits, rate limits, time constants), the same for every vehicle (else UsageError)."""
    channels = actuators.channel_arrays(vehicles[0])
    for v in vehicles[1:]:
        if any(not np.array_equal(a, b) for a, b in zip(actuators.channel_arrays(v), channels)):
            raise UsageError("--scale: the draws change the actuators (limits, rates, lags), which the sweep's vehicles share")
    return channels


@dataclass(frozen=True)
class SweepResult:
    t_s: np.ndarray            # (M,) times of the kept records
    x: np.ndarray              # (N, M, 13) states at those times (NaN after a diverged vehicle's end)
    records: np.ndarray        # (N,) records each vehicle reached (n_steps + 1 unless it diverged)
    n_steps: int
    every: int                 # steps between kept records
    cpu_s: float               # CPU time of the compiled call, every thread
    wall_s: float


def sweep(vehicles: list[VehicleParams], u_cmd: np.ndarray, x0: np.ndarray, dt_s: float, env: Environment,
          every: int = 1) -> SweepResult:
    """Every vehicle from x0 ((13,), or (N, 13): one each) under the same commanded inputs (``u_cmd``
    (n_steps + 1, 5)); records kept every ``every`` steps."""
    masses, hydrostatics, fins, propeller, damping, contact = batched_vehicle(vehicles)
    x0s = np.array(np.broadcast_to(np.asarray(x0, dtype=float), (len(vehicles), 13)), dtype=float, order="C")
    channels = shared_actuators(vehicles)
    cpu0, wall0 = time.process_time(), clock.monotonic()
    records, x = model.batch_trajectory_kernel(x0s, np.zeros(u_cmd.shape[1]), np.ascontiguousarray(u_cmd, dtype=float),
                                               float(dt_s), masses, hydrostatics, fins, propeller, damping, contact,
                                               water_kernel_args(env), *channels, int(every))
    cpu, wall = time.process_time() - cpu0, clock.monotonic() - wall0
    return SweepResult(np.arange(x.shape[1]) * every * dt_s, x, records, len(u_cmd) - 1, every, cpu, wall)


def trajectory_numbers(res: SweepResult) -> dict[str, np.ndarray]:
    """Per vehicle, from the kept records (up to its last): final position, depth and heading change,
    roll range (deg), diverged (1.0 when it stopped early)."""
    kept = np.clip((res.records - 1) // res.every, 0, res.x.shape[1] - 1)
    rows = np.arange(len(res.x))
    end = res.x[rows, kept]
    euler = np.degrees(frames.euler_from_quat(res.x[:, :, 3:7]))   # a diverged record's NaN roll and yaw stay NaN
    yaw = np.unwrap(np.where(np.isfinite(euler[:, :, 2]), euler[:, :, 2], 0.0), period=360.0, axis=1)
    return {"final_north_m": end[:, 0], "final_east_m": end[:, 1], "final_depth_m": end[:, 2],
            "depth_change_m": end[:, 2] - res.x[:, 0, 2], "heading_change_deg": yaw[rows, kept] - yaw[:, 0],
            "roll_min_deg": np.nanmin(euler[:, :, 0], axis=1), "roll_max_deg": np.nanmax(euler[:, :, 0], axis=1),
            "diverged": (res.records < res.n_steps + 1).astype(float)}


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("sweep", help="one open-loop experiment on N vehicles with drawn coefficients, at once",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="open-loop event file (as auv-sitl openloop) or a shipped mission's name")
    p.add_argument("--vehicle", default="etv", help="shipped vehicle name or vehicle TOML path (default etv)")
    p.add_argument("--draws", type=int, default=1000, help="number of vehicles N (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="the generator's seed (default 0)")
    p.add_argument("--scale", action="append", default=[], metavar="NAME=DIST",
                   help="a coefficient's scale factor: NAME=normal:MEAN,STD, NAME=uniform:LOW,HIGH or NAME=FACTOR (repeatable)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: the file's duration_s)")
    p.add_argument("--dt", type=float, default=0.1, help="physics step, s (default 0.1)")
    p.add_argument("--record-every", type=float, default=1.0, metavar="S",
                   help="keep each vehicle's state every S simulated seconds (default 1)")
    p.add_argument("--out", help="per-draw CSV (default logs/sweep_<file>_<vehicle>.csv)")
    p.set_defaults(func=run)
    return p


def run(a: argparse.Namespace) -> int:
    if a.draws < 1:
        raise UsageError(f"--draws {a.draws}: must be >= 1")
    scales = [parse_scale(s) for s in a.scale]
    for s in scales:
        try:
            check_coefficient(a.vehicle, s.name)
        except CoefficientError as e:
            raise UsageError(f"--scale '{s.name}': {e}") from None
    path = resolve_mission(a.file)
    base = load_vehicle(a.vehicle)
    schedule = load_open_loop(path, base)
    duration, x0 = start_state(path, schedule, a.duration, a.dt, None, None, None)
    n = int(round(duration / a.dt))
    every = max(1, int(round(a.record_every / a.dt)))
    factors = draw_factors(scales, a.draws, a.seed)
    vehicles = scaled_vehicles(a.vehicle, [s.name for s in scales], factors)
    x0s = np.array([surface_start(v, x0) for v in vehicles])   # each as `auv-sitl openloop` starts it
    res = sweep(vehicles, commanded_inputs(schedule, n, a.dt), x0s, a.dt, Environment(), every)
    numbers = trajectory_numbers(res)
    out = Path(a.out) if a.out else Path("logs") / f"sweep_{Path(a.file).stem}_{base.name}.csv"
    _write_csv(out, [s.name for s in scales], factors, numbers)
    steps = a.draws * n
    print(f"sweep: {path.name} on {a.draws} × {base.name}, {n} steps of {a.dt:g} s: {steps:.3g} vehicle-steps in "
          f"{res.wall_s:.2f} s wall, {res.cpu_s:.2f} s CPU ({steps / res.cpu_s / 1e6:.2f} M vehicle-steps per CPU-s)")
    for k, v in numbers.items():
        if k != "diverged":
            print(f"  {k:<20} mean {np.nanmean(v):+10.3f}   std {np.nanstd(v):8.3f}   "
                  f"min {np.nanmin(v):+10.3f}   max {np.nanmax(v):+10.3f}")
    print(f"  diverged             {int(numbers['diverged'].sum())} of {a.draws}")
    print(f"  per draw: {out}")
    return 0


def _write_csv(path: Path, names: list[str], factors: np.ndarray, numbers: dict[str, Any]) -> None:
    with user_path(path.parent, "create the output directory"):
        path.parent.mkdir(parents=True, exist_ok=True)
    with user_path(path, "write the sweep"), open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["draw", *(f"scale:{n}" for n in names), *numbers])
        for i in range(len(factors)):
            w.writerow([i, *map(repr, factors[i].tolist()), *(repr(float(v[i])) for v in numbers.values())])
