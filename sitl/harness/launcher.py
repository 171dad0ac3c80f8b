"""``auv-sitl run MISSION``: fly a mission end to end — simulator and autopilot as two processes.

The launcher starts ``python -m sitl`` (the simulator, HIL server) and ``python -m autopilot`` (the
vehicle's software) at once, each told to wait for its arguments (`auvlink.process.command_line`),
so that their imports and numba's start-up overlap its own work; it then validates the mission
and the flags (one-line errors: both processes are killed before they have done anything), hands
the simulator its arguments (a free loopback port), the autopilot its own once the simulator is
listening, shows progress, waits for the simulator to finish, stops the autopilot, reads the
run's MCAP log while the autopilot exits and prints the mission report
(``sitl/harness/mission_report.py``). Exit codes:

====  ==========================================================================
0     the mission completed and every check passed
1     the mission ran but a check failed
2     bad input (mission file, vehicle file, flag): nothing was flown
3-5   the simulator stopped early: 3 autopilot lost, 4 non-finite state, 5 seafloor
6     the mission was not the one given: a ground station replaced, cleared or restarted it
      mid-run (the report says when); never PASSED, whatever the checks say
130   interrupted (Ctrl-C, or SIGTERM to the launcher): both processes stopped, the log closed and readable
128+N the simulator was killed by signal N (137: SIGKILL): the time simulated is the log's last state
====  ==========================================================================

Both children are told the launcher's pid (``--parent-pid``): a killed launcher's simulator stops
with ``launcher_lost`` (exit 7, log closed) and its autopilot disarms, tells its ground station and
exits 5 (docs/robustness.md "Exit statuses").

From Python the same run is ``run_mission(MISSION, ...)``, which returns a ``RunOutcome``
(``sitl.run_mission``; the ``fly_mission`` fixture calls it too).

This is the one module that knows both processes: it reads the mission file with the
autopilot's parser (to reject a bad file before anything is flown), but it shares nothing with
either process at run time except their arguments and the log.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from auvlink.process import ARGS_ON_STDIN
from auvlink.signing import HIL_KEY_ENV, new_passphrase
from sitl import clock
from sitl.errors import UsageError, user_path
from sitl.harness import preflight
from sitl.harness.missions import resolve_mission
from sitl.log import live

# The plant (numpy, numba), the report and the faults are imported where they are used: the
# children start before they load (`_start_process`), so their ≈ 0.4 s overlap its own start-up.
if TYPE_CHECKING:
    from sitl.harness.mission_report import MissionReport
    from sitl.plant.params import VehicleParams

EXIT_CHECK_FAILED = 1
EXIT_USAGE = 2
EXIT_NOT_AS_PLANNED = 6
EXIT_INTERRUPTED = 130
PROGRESS_PREFIX = "progress "

Vector = str | Sequence[float]     # "N,E,D" as on the command line, or the numbers


@dataclass(frozen=True)
class MissionOptions:
    """How to fly a mission: the ``auv-sitl run`` flags as values (``run_mission``'s keywords)."""

    mission: str                            # event file (CSV), QGroundControl .plan, or a shipped mission's name
    vehicle: str = "etv"                    # shipped vehicle name or vehicle TOML path
    speed: float | None = None              # × real time; None: lockstep, as fast as possible
    seed: int = 0                           # sensor noise seed
    checks: Mapping[str, float] = field(default_factory=dict)  # mission check overrides (docs/missions.md)
    params: Mapping[str, float] = field(default_factory=dict)  # autopilot parameters, after param_files
    log: str | Path | None = None           # MCAP path (default logs/<UTC>_<mission>_<vehicle>.mcap)
    noise: bool = True
    truth: bool = False                     # the autopilot uses the simulator's truth as its estimate
    duration_s: float | None = None         # mission length (default: the file's duration_s)
    max_duration_s: float = 3600.0          # limit for missions without a duration (.plan)
    dt_s: float = 0.1                       # physics step
    param_files: Sequence[str | Path] = ()  # autopilot parameter files, after the vehicle's own
    vehicle_params: bool = True             # load the vehicle's own gains (VEHICLE.parm)
    gcs: Sequence[str] = ()                 # the autopilot's ground-control endpoints; () none
    hil: str | None = None                  # HIL address (default: a free loopback UDP port)
    hil_allow_remote: bool = False          # let --hil name an address beyond the loopback (warned)
    gcs_key_file: str | None = None         # sign the ground-control link with this key file
    start_ned: Vector | None = None         # initial position, m
    start_euler_deg: Vector | None = None   # initial roll, pitch, yaw, deg
    current_ned: Vector | None = None       # uniform current, m/s
    origin: Vector | None = None            # geodetic origin LAT,LON, deg
    seafloor_m: float | None = None         # seafloor depth, m
    water_density_kg_m3: float | None = None  # water density (default: the simulator's, 1026)
    faults: Sequence[str] = ()              # fault specs (docs/faults.md)
    progress: bool = False                  # a progress bar (terminal) or lines (elsewhere) on stderr
    verbose: bool = False                   # echo the autopilot's messages on stderr
    foxglove: str | None = None             # serve the Foxglove live view on HOST:PORT (docs/logging.md)

    @property
    def mode(self) -> str:
        return "lockstep" if self.speed is None else f"real time ×{self.speed:g}"

    def own_param_files(self) -> list[Path]:
        """The autopilot's parameter files, in the order applied."""
        return autopilot_param_files(self.vehicle, [str(f) for f in self.param_files], self.vehicle_params)


@dataclass(frozen=True)
class RunOutcome:
    """What ``run_mission`` returns (also the ``fly_mission`` fixture's result)."""

    options: MissionOptions
    exit_code: int                   # auv-sitl run's exit code (module docstring)
    status: str                      # the simulator's exit status (completed, duration_reached, ...)
    reason: str
    log_path: Path
    sim_time_s: float
    wall_time_s: float
    report: MissionReport | None
    faults: tuple[str, ...] = ()     # sitl.sim.faults.fault_outcome lines (only for a run with faults)
    surfaced_for_depth_loss: bool = False

    @property
    def passed(self) -> bool:
        return self.exit_code == 0

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def summary(self) -> str:
        """The report as ``auv-sitl run`` prints it."""
        o = self.options
        lines = [f"mission: {o.mission} on {o.vehicle} ({o.mode}, noise {'on' if o.noise else 'off'}, seed {o.seed}"
                 f"{', truth estimate' if o.truth else ''})"]
        param_files = o.own_param_files()
        if param_files:
            lines.append(f"params:  {', '.join(str(f) for f in param_files)}")
        lines.append(f"result:  {self.status}{': ' + self.reason if self.reason else ''}")
        lines.append(f"time:    {self.sim_time_s:.1f} s simulated in {self.wall_time_s:.1f} s wall "
                     f"(×{self.real_time_factor:.1f} real time)")
        if self.faults:
            lines += ["faults:", *(f"  {line}" for line in self.faults)]
            if self.surfaced_for_depth_loss:
                lines.append("  the autopilot lost depth, aborted the mission and surfaced")
        if self.report is not None:
            from sitl.harness.mission_report import format_report

            lines.append(format_report(self.report))
        lines.append(f"log:     {self.log_path}" if self.log_path.exists()
                     else f"log:     none ({self.log_path} was not written: the run stopped before the simulator opened it)")
        verdict = {0: "PASSED", EXIT_CHECK_FAILED: "FAILED (a check failed)", EXIT_INTERRUPTED: "INTERRUPTED",
                   EXIT_NOT_AS_PLANNED: "NOT PASSED (the mission was replaced or restarted mid-run)",
                   128 + signal.SIGKILL: "FAILED (the simulator was killed)"}
        lines.append(f"verdict: {verdict.get(self.exit_code, f'FAILED (simulator exit {self.exit_code})')}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The outcome as ``--summary-json`` writes it."""
        d: dict[str, Any] = {"exit_code": self.exit_code, "passed": self.passed, "status": self.status,
                             "reason": self.reason, "log": str(self.log_path), "sim_time_s": self.sim_time_s,
                             "wall_time_s": self.wall_time_s, "real_time_factor": self.real_time_factor}
        if self.report is not None:
            d["steps"], d["stale_steps"], d["mission_events"] = (self.report.steps, self.report.stale_steps,
                                                                self.report.events)
            d["legs"] = [vars(g) | {"length_s": g.length_s} for g in self.report.legs]
            d["checks"] = [vars(c) for c in self.report.checks]
            d["estimator"] = self.report.estimator
        if self.faults:
            d["faults"] = list(self.faults)
            d["surfaced_for_depth_loss"] = self.surfaced_for_depth_loss
        return d


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port that is free on ``host`` right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


# MAV_CMD_NAV_LOITER_UNLIM, _TURNS, _TIME: the heading target circles, the report judges their depth only
LOITER_COMMANDS = (17, 18, 19)


def load_mission(path: str, max_rpm: float, fin_max_deg: float, duration_s: float | None = None
                 ) -> tuple[str, float | None, dict[str, float], dict[str, float]]:
    """(kind, duration_s, checks, start keys) of a mission file (its checks known by name), with
    ``duration_s`` (``--duration``) checked as the autopilot checks it; raises a one-line SitlError
    or AutopilotError."""
    p = Path(path)
    if not p.is_file():
        shipped = " (nor a shipped mission: auv-sitl missions lists them)" if len(p.parts) == 1 else ""
        raise UsageError(f"{path}: no such mission file{shipped}")
    if p.suffix.lower() == ".plan":
        from autopilot.mission.plan import load_plan

        load_plan(p)
        return "plan", None, {}, {}
    from autopilot.mission.events import load_event_file, with_duration

    m = load_event_file(p, max_rpm=max_rpm, fin_max_deg=fin_max_deg)
    if duration_s is not None:
        with_duration(m, duration_s)   # a --duration before the last event: refused before anything starts
    preflight.check_file_checks(path, m.checks, m.check_lines)
    return m.kind, m.duration_s, dict(m.checks), dict(m.start)


def loiter_items(path: str) -> frozenset[int]:
    """Sequence numbers of a .plan's loiter items (``LOITER_COMMANDS``)."""
    from autopilot.mission.plan import load_plan

    return frozenset(it.seq for it in load_plan(path).items if it.command in LOITER_COMMANDS)


def autopilot_param_files(vehicle: str, extra: list[str], use_vehicle_file: bool = True) -> list[Path]:
    """The autopilot's parameter files, in the order applied: the vehicle's own gains (``NAME.parm``
    beside its TOML, as ArduPilot SITL keeps default parameters per frame), then ``--param-file``."""
    from sitl.plant.params import vehicle_path

    own = vehicle_path(vehicle).with_suffix(".parm")
    return ([own] if use_vehicle_file and own.is_file() else []) + [Path(f) for f in extra]


def shallow_target_warnings(path: str, params: VehicleParams, autopilot_params: dict[str, float]) -> list[str]:
    """One line per closed-loop event whose depth target lies inside the depth deadband of the
    surface: the fins rest at trim there, so a positively buoyant vehicle floats on the surface,
    its upper rudder out of the water (half the yaw authority; docs/missions.md)."""
    if Path(path).suffix.lower() == ".plan" or params.buoyancy_n <= params.weight_n:
        return []
    from autopilot.mission.events import ClosedLoopEvent, load_event_file
    from autopilot.params import DEFAULT_SPECS

    db_m = autopilot_params.get("DEPTH_DB_M", next(s.default for s in DEFAULT_SPECS if s.name == "DEPTH_DB_M"))
    return [f"{path}: t = {e.t_s:g} s: depth_m {e.depth_m:g} is within the depth deadband (DEPTH_DB_M = {db_m:g} m) "
            f"of the surface: the vehicle ({params.buoyancy_n - params.weight_n:.1f} N buoyant) will float up to the surface"
            for e in load_event_file(path).events if isinstance(e, ClosedLoopEvent) and e.depth_m < db_m]


def parse_key_values(items: Sequence[str], flag: str) -> dict[str, float]:
    """``KEY=NUMBER`` flag values as a mapping; raises UsageError naming the flag."""
    out: dict[str, float] = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[key.strip()] = float(value)
        except ValueError:
            raise UsageError(f"{flag} '{item}': expected KEY=NUMBER") from None
    return out


def _vector_text(v: Vector) -> str:
    return v if isinstance(v, str) else ",".join(repr(float(x)) for x in v)


def _text_or_none(v: Vector | None) -> str | None:
    return None if v is None else _vector_text(v)


def _sim_command(o: MissionOptions, plan: _Plan) -> list[str]:
    cmd = [sys.executable, "-m", "sitl", "--vehicle", o.vehicle, "--hil", plan.hil, "--dt", repr(o.dt_s),
           "--duration", repr(plan.sim_duration_s), "--log", str(plan.log_path), "--seed", str(o.seed),
           "--noise", "on" if o.noise else "off", "--progress", "--parent-pid", str(os.getpid())]
    if o.speed is not None:
        cmd += ["--speed", repr(o.speed)]
    if o.hil_allow_remote:
        cmd.append("--hil-allow-remote")
    for flag, text in plan.start_flags.items():
        cmd.append(f"{flag}={text}")          # one word: a vector may start with '-'
    for flag, v in (("--current-ned", o.current_ned), ("--origin", o.origin)):
        if v is not None:
            cmd.append(f"{flag}={_vector_text(v)}")  # one word: a vector may start with '-'
    if o.seafloor_m is not None:
        cmd += ["--seafloor-m", repr(o.seafloor_m)]
    if o.water_density_kg_m3 is not None:
        cmd += ["--water-density", repr(o.water_density_kg_m3)]
    for f in o.faults:
        cmd += ["--fault", f]
    if o.foxglove is not None:
        cmd += ["--foxglove", o.foxglove]
    return cmd


def _autopilot_command(o: MissionOptions, plan: _Plan) -> list[str]:
    params = plan.vehicle
    fin_max_deg = math.degrees(min(f.max_deflection_rad for f in params.fins))
    cmd = [sys.executable, "-m", "autopilot", "--hil", plan.hil, "--mission", str(plan.mission), "--auto-arm",
           "--max-rpm", repr(params.propeller.max_rpm), "--fin-max-deg", repr(fin_max_deg),
           "--parent-pid", str(os.getpid())]
    if o.speed is not None:
        cmd += ["--speed", repr(o.speed)]   # its link timeout in simulated seconds
    if o.truth:
        cmd.append("--truth")
    if o.duration_s is not None:
        cmd += ["--duration", repr(o.duration_s)]
    for f in plan.param_files:
        cmd += ["--param-file", str(f)]
    for name, value in o.params.items():
        cmd += ["--param", f"{name}={float(value)!r}"]
    for g in o.gcs or ("none",):
        cmd += ["--gcs", g]
    if o.gcs_key_file is not None:
        cmd += ["--gcs-key-file", str(o.gcs_key_file)]
    return cmd


PROGRESS_LINE_EVERY_S = 10.0   # wall seconds between plain progress lines (stderr not a terminal)


class _Progress:
    """Progress on simulated seconds, fed by the simulator's ``progress T`` lines: a tqdm bar on a
    terminal (``mode="bar"``); plain lines at most every ``PROGRESS_LINE_EVERY_S`` wall seconds
    when stderr is a file or a CI log (``mode="lines"``), so a short run prints none; nothing
    for ``mode="off"``."""

    def __init__(self, total_s: float, mode: str, out=None, wall_s=clock.monotonic) -> None:
        self.mode = mode
        self.total_s = total_s
        self.out = out if out is not None else sys.stderr
        self.wall_s = wall_s
        self.bar = None
        if mode == "bar":
            from tqdm import tqdm

            self.bar = tqdm(total=round(total_s), unit="sim s", dynamic_ncols=True, leave=False, file=self.out)
        self.t_s = 0.0
        self.lines: list[str] = []
        self._wall0 = self._last_line = wall_s()

    def feed(self, stream) -> None:
        for line in stream:
            if line.startswith(PROGRESS_PREFIX):
                try:
                    t = float(line[len(PROGRESS_PREFIX):])
                except ValueError:
                    continue
                self.t_s = t
                if self.bar is not None:
                    self.bar.update(max(0, round(t) - self.bar.n))
                elif self.mode == "lines":
                    self._line(t)
            else:
                self.lines.append(line.rstrip("\n"))

    def _line(self, t_s: float) -> None:
        now = self.wall_s()
        if now - self._last_line < PROGRESS_LINE_EVERY_S:
            return
        self._last_line = now
        elapsed = now - self._wall0
        rate = f", ×{t_s / elapsed:.0f} real time" if elapsed > 0 else ""
        pct = f" ({100.0 * t_s / self.total_s:.0f} %)" if self.total_s > 0 else ""
        print(f"auv-sitl run: {t_s:.0f} of {self.total_s:.0f} s simulated{pct} in {elapsed:.0f} s{rate}",
              file=self.out, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def progress_mode(no_progress: bool, stderr_is_terminal: bool) -> str:
    """``off`` with --no-progress, else a bar on a terminal and plain lines elsewhere (CI logs)."""
    return "off" if no_progress else ("bar" if stderr_is_terminal else "lines")


def run_mission(mission: str | Path, *, vehicle: str = "etv", speed: float | None = None, seed: int = 0,
                checks: Mapping[str, float] | None = None, params: Mapping[str, float] | None = None,
                log: str | Path | None = None, **options: Any) -> RunOutcome:
    """Fly ``mission`` end to end (the simulator and the autopilot as two processes) and judge it.

    The keywords are `MissionOptions`' fields (``checks`` override the mission file's checks,
    ``params`` set autopilot parameters). Bad input (mission, vehicle, parameter file, option)
    raises a one-line `sitl.errors.SitlError` or `autopilot.errors.AutopilotError` before
    anything is flown; a run that flew returns its outcome, whatever its verdict."""
    return _fly(MissionOptions(mission=str(mission), vehicle=vehicle, speed=speed, seed=seed, checks=dict(checks or {}),
                               params=dict(params or {}), log=log, **options))


@dataclass(frozen=True)
class _Plan:
    """A validated mission, ready to fly."""

    mission: Path                    # the file (a shipped mission's, for a name)
    vehicle: VehicleParams
    kind: str                        # "closed", "open" or "plan"
    checks: dict[str, float]
    param_files: list[Path]
    sim_duration_s: float            # the simulator's limit
    log_path: Path
    hil: str
    start_flags: dict[str, str] = field(default_factory=dict)   # the simulator's --start-* flags


@dataclass(frozen=True)
class _Processes:
    """How the two processes ended."""

    sim_rc: int
    interrupted: str                 # what stopped the run ("Ctrl-C", "SIGTERM"), or ""
    sim_time_s: float                # from the simulator's progress lines
    wall_time_s: float
    ap_lines: list[str]              # complete after finish()
    sim_err: list[str]
    finish: Callable[[], None]       # waits for the autopilot (told to stop) and the output readers


def _fly(o: MissionOptions) -> RunOutcome:
    # both start at once: their imports (and numba's start-up) run while the launcher checks
    env = dict(os.environ, PYTHONUNBUFFERED="1", **{HIL_KEY_ENV: new_passphrase()})
    # a Ctrl-C between the two starts kills the first too; a child whose Popen it interrupts ends
    # at its stdin's end, when the launcher exits
    started: list[subprocess.Popen] = []
    try:
        started.append(_start_process("sitl", env))
        started.append(_start_process("autopilot", env, merge_stderr=True))
        plan = _prepare(o)
    except BaseException:
        _kill(*started)
        raise
    sim, ap = started
    procs = _run_processes(o, plan, sim, ap)
    try:
        outcome = _outcome(o, plan, procs)    # while the autopilot exits
    finally:
        procs.finish()
    if o.verbose:
        for line in procs.ap_lines:
            print(f"autopilot | {line.rstrip()}", file=sys.stderr)
    return outcome


def _outcome(o: MissionOptions, plan: _Plan, procs: _Processes) -> RunOutcome:
    if procs.interrupted:
        return RunOutcome(o, EXIT_INTERRUPTED, "interrupted", f"stopped by {procs.interrupted}", plan.log_path,
                          procs.sim_time_s, procs.wall_time_s, None)
    if procs.sim_rc < 0:
        return _killed(o, plan, procs)
    if procs.sim_rc == EXIT_USAGE or not plan.log_path.exists():
        procs.finish()   # the autopilot's last lines may name the problem
        detail = (next((l for l in reversed(procs.sim_err) if l.strip()), "")
                  or next((l for l in reversed(procs.ap_lines) if "error" in l), ""))
        raise UsageError(detail.strip().removeprefix("auv-sitl sim: error: ")
                         or f"the simulator exited with code {procs.sim_rc}")
    return _judge(o, plan, procs)


def _prepare(o: MissionOptions) -> _Plan:
    """Check everything the two processes would refuse, before the simulator is given its
    arguments and the autopilot starts (one-line errors)."""
    from sitl.harness.mission_report import merge_checks
    from sitl.plant.params import load_vehicle
    from sitl.plant.sensors import sensor_params_from_mapping
    from sitl.sim.faults import parse_faults

    params = load_vehicle(o.vehicle)
    sensor_params_from_mapping(params.sensors, source=str(params.source))  # the simulator's check, before it starts
    fin_max_deg = math.degrees(min(f.max_deflection_rad for f in params.fins))
    mission = resolve_mission(o.mission)
    kind, file_duration, file_checks, file_start = load_mission(str(mission), params.propeller.max_rpm, fin_max_deg,
                                                                  o.duration_s)
    checks = merge_checks(file_checks, o.checks)
    param_files = o.own_param_files()
    from autopilot.params import DEFAULT_SPECS, ParameterStore, load_param_file

    ap_params: dict[str, float] = {}
    for f in param_files:
        ap_params.update(load_param_file(str(f), DEFAULT_SPECS))
    ap_params.update(o.params)
    ParameterStore(DEFAULT_SPECS, ap_params)  # names and ranges, as the autopilot will check them
    preflight.param_conflicts(params, param_files, o.params)
    for line in shallow_target_warnings(str(mission), params, ap_params):
        print(f"auv-sitl run: warning: {line}", file=sys.stderr)
    parse_faults(list(o.faults)).check_vehicle([math.degrees(f.max_deflection_rad) for f in params.fins])
    if o.foxglove is not None:
        host, port = live.parse_address(o.foxglove)
        print(f"auv-sitl run: Foxglove live view on {live.url(host, port)}", file=sys.stderr)
        warning = live.exposure_warning(host)
        if warning:
            print(f"auv-sitl run: {warning}", file=sys.stderr)
    duration = o.duration_s if o.duration_s is not None else file_duration
    if duration is None:
        duration = o.max_duration_s
    if o.speed is not None and not (math.isfinite(o.speed) and o.speed > 0):
        raise UsageError(f"--speed {o.speed:g}: must be a positive factor")
    preflight.check_timing(duration, o.max_duration_s, o.dt_s, o.speed)

    log_path = (Path(o.log) if o.log else
                Path("logs") / f"{clock.utc_timestamp()}_{Path(o.mission).stem}_{params.name}.mcap")
    # the simulator's own limit is a guard: the autopilot ends the run when the mission is complete
    sim_duration = duration + 10.0 if kind != "plan" else duration
    plan = _Plan(mission, params, kind, checks, param_files, sim_duration, log_path,
                 o.hil or f"udp:127.0.0.1:{free_udp_port()}",
                 preflight.start_flags(file_start, _text_or_none(o.start_ned), _text_or_none(o.start_euler_deg)))
    env, start_ned_m = preflight.simulator_world(_sim_command(o, plan)[3:])   # what the simulator would refuse
    if kind == "plan":
        for line in preflight.plan_checks(str(mission), env, start_ned_m, ap_params):
            print(f"auv-sitl run: warning: {line}", file=sys.stderr)
    preflight.check_output(log_path, "--log", make_parent=True)    # last: it creates the log's directory
    return plan


def _start_process(module: str, env: Mapping[str, str], merge_stderr: bool = False) -> subprocess.Popen:
    """``python -m MODULE`` started before its command line is known (`auvlink.process.ARGS_ON_STDIN`:
    it loads its modules meanwhile; `_give_arguments` sends them). Its environment carries the
    run's HIL key (never a command line, which other local users can read): the link is signed,
    so no third process can take it (docs/hil.md "Signing")."""
    return subprocess.Popen([sys.executable, "-m", module, ARGS_ON_STDIN], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT if merge_stderr else subprocess.PIPE,
                            text=True, env=env)


def _give_arguments(proc: subprocess.Popen, command: Sequence[str]) -> None:
    """The arguments of a `_start_process` process (``command`` without ``python -m MODULE``)."""
    assert proc.stdin is not None   # stdin=PIPE
    try:
        proc.stdin.write(json.dumps(list(command[3:])) + "\n")
        proc.stdin.close()
    except BrokenPipeError:        # it died starting up: its exit status and output say why
        pass


def _kill(*procs: subprocess.Popen) -> None:
    """Kill and reap: for processes still waiting for their arguments (they have only imported
    modules: no file, no socket), or when the launcher itself fails."""
    for proc in procs:
        proc.kill()
        proc.wait()


def _run_processes(o: MissionOptions, plan: _Plan, sim: subprocess.Popen, ap: subprocess.Popen) -> _Processes:
    """Give the started simulator its arguments, and the autopilot its own once the simulator is
    listening (its first line: the autopilot heart-beats once a wall second until answered, so a
    heartbeat sent before the simulator's socket exists costs up to a second); show progress,
    wait for the simulator, tell the autopilot to stop; on Ctrl-C stop both (the simulator closes
    its log). Returns as soon as the simulator has ended: the caller reads the log while the
    autopilot exits, then calls ``finish()`` (waits for it and for the output readers)."""
    t0 = clock.monotonic()
    _give_arguments(sim, _sim_command(o, plan))
    progress = _Progress(plan.sim_duration_s, progress_mode(not o.progress, sys.stderr.isatty()))
    ap_lines: list[str] = []
    sim_err: list[str] = []
    assert sim.stdout is not None and sim.stderr is not None and ap.stdout is not None  # stdout=/stderr=PIPE
    sim_out, sim_errors, ap_out = sim.stdout, sim.stderr, ap.stdout
    ended: queue.SimpleQueue[subprocess.Popen] = queue.SimpleQueue()   # each process once, when it exits
    listening = threading.Event()    # the simulator printed its first line (or ended)
    readers = [threading.Thread(target=progress.feed, args=(_noting_first_line(sim_out, listening),), daemon=True),
               threading.Thread(target=lambda: sim_err.extend(sim_errors), daemon=True),
               threading.Thread(target=lambda: ap_lines.extend(ap_out), daemon=True),
               *(threading.Thread(target=_report_exit, args=(p, ended), daemon=True) for p in (sim, ap))]
    for r in readers:
        r.start()
    interrupted, ap_started = "", False
    try:
        listening.wait()
        _give_arguments(ap, _autopilot_command(o, plan))
        ap_started = True
        while (proc := ended.get()) is not sim:   # the autopilot ended first
            if proc.returncode == EXIT_USAGE:
                # the autopilot refused its command line (e.g. a parameter value): stop at once
                # instead of waiting for the simulator's connect timeout
                sim.send_signal(signal.SIGINT)
                try:
                    sim.wait(timeout=15)
                except subprocess.TimeoutExpired:   # still busy (compiling its kernels on a fresh install)
                    sim.kill()
                    sim.wait()
                _join(readers)                      # the autopilot's last lines say why
                detail = next((l for l in reversed(ap_lines) if l.strip()), "the autopilot refused its arguments")
                raise UsageError(detail.strip().removeprefix("autopilot: error: "))
        sim_rc = sim.wait()
    except KeyboardInterrupt as stop:
        interrupted = "SIGTERM" if isinstance(stop, Terminated) else "Ctrl-C"
        if not ap_started:
            ap.kill()       # still waiting for its arguments: nothing to stop cleanly
        for proc in (sim, ap):
            if proc.returncode is None:
                proc.send_signal(signal.SIGINT)
        try:
            sim_rc = sim.wait(timeout=15)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim_rc = sim.wait()
    except BaseException:   # the autopilot refused its arguments (UsageError), or a bug
        _kill(sim, ap)
        _join(readers)
        progress.close()
        raise
    wall_s = clock.monotonic() - t0
    if ap.returncode is None:
        ap.send_signal(signal.SIGTERM)

    def finish() -> None:
        try:
            ap.wait(timeout=5)
        except subprocess.TimeoutExpired:
            ap.kill()
            ap.wait()
        _join(readers)
        progress.close()

    return _Processes(sim_rc, interrupted, progress.t_s, wall_s, ap_lines, sim_err, finish)


def _noting_first_line(lines: Iterable[str], seen: threading.Event) -> Iterator[str]:
    """``lines``, setting ``seen`` at the first one and when they end."""
    try:
        for line in lines:
            seen.set()
            yield line
    finally:
        seen.set()


def _report_exit(proc: subprocess.Popen, ended: queue.SimpleQueue[subprocess.Popen]) -> None:
    proc.wait()
    ended.put(proc)


def _join(threads: Sequence[threading.Thread], timeout_s: float = 2.0) -> None:
    for t in threads:
        t.join(timeout=timeout_s)


def _killed(o: MissionOptions, plan: _Plan, procs: _Processes) -> RunOutcome:
    """The simulator died of a signal (exit 128 + N): no result in its log; the time simulated is
    the log's last state (written up to the simulator's last flush), not its last progress line."""
    from sitl.log.reader import read_messages

    sig = -procs.sim_rc
    name = signal.Signals(sig).name if sig in signal.valid_signals() else f"signal {sig}"
    try:
        states, _ = read_messages(plan.log_path, ["/sim/state"])
        sim_time, where = (states[-1].data["t_s"], "its log's last state") if states else (0.0, "no state logged")
    except Exception as exc:  # an unfinished log the reader cannot open: say so, keep the progress time
        sim_time, where = procs.sim_time_s, f"its last progress line (log unreadable: {type(exc).__name__})"
    reason = f"the simulator was killed by {name} at t={sim_time:.1f} s ({where}; auv-sitl recover repairs the log)"
    return RunOutcome(o, 128 + sig, "simulator_killed", reason, plan.log_path, sim_time, procs.wall_time_s, None)


def _judge(o: MissionOptions, plan: _Plan, procs: _Processes) -> RunOutcome:
    """Read the run's log: the simulator's result, the mission report, the fault outcome."""
    from sitl.harness.mission_report import analyse, trace_from_log
    from sitl.log.reader import read_messages
    from sitl.sim.faults import fault_outcome

    _, scan = read_messages(plan.log_path, [])
    result = scan.metadata.get("sitl.result", {})
    status = result.get("status", "unknown")
    reason = result.get("reason", "")
    sim_time = float(result.get("t_end_s", procs.sim_time_s))
    report = None
    try:
        report = analyse(trace_from_log(plan.log_path), plan.checks, completed=(status == "completed"),
                         heading_free_items=loiter_items(str(plan.mission)) if plan.kind == "plan" else (),
                         goal_driven=(plan.kind == "plan"))
    except ValueError as e:  # the log cannot be judged (e.g. no autopilot status): said in the reason
        reason = f"{reason}; {e}" if reason else str(e)
    if procs.sim_rc != 0:
        code = procs.sim_rc
    elif report is not None and not report.flown_as_planned:
        code = EXIT_NOT_AS_PLANNED
    elif report is None or not report.passed:
        code = EXIT_CHECK_FAILED
    else:
        code = 0
    fo = fault_outcome(plan.log_path) if o.faults else None
    return RunOutcome(o, code, status, reason, plan.log_path, sim_time, procs.wall_time_s, report,
                      fo.lines if fo else (), fo.surfaced_for_depth_loss if fo else False)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("mission", help="mission: an event file (paper Table 1/2 CSV) or a QGroundControl .plan, "
                                   "or a shipped mission's name (auv-sitl missions)")
    p.add_argument("--vehicle", default="etv", help="shipped vehicle name or vehicle TOML path (default etv)")
    p.add_argument("--duration", type=float, help="mission length, s (default: the file's duration_s)")
    p.add_argument("--max-duration", type=float, default=3600.0,
                   help="time limit for missions without a duration (.plan), s (default 3600)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--realtime", dest="speed", action="store_const", const=1.0,
                      help="pace the simulation to the wall clock (watch it with a ground station)")
    mode.add_argument("--speed", type=float, help="pace at N × real time (default: lockstep, as fast as possible)")
    p.add_argument("--dt", type=float, default=0.1, help="physics step, s (default 0.1)")
    p.add_argument("--truth", action="store_true", help="the autopilot uses the simulator's truth instead of its estimator")
    p.add_argument("--seed", type=int, default=0, help="sensor noise seed (default 0)")
    p.add_argument("--noise", choices=("on", "off"), default="on")
    p.add_argument("--check", action="append", default=[], metavar="KEY=VALUE",
                   help="override a mission check (repeatable; see docs/missions.md)")
    p.add_argument("--param-file", action="append", default=[], metavar="FILE",
                   help="autopilot parameter file, NAME VALUE per line (repeatable; after the vehicle's own "
                        "VEHICLE.parm, before --param)")
    p.add_argument("--no-vehicle-params", action="store_true",
                   help="do not load the vehicle's own autopilot gains (VEHICLE.parm beside its TOML)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="set an autopilot parameter (repeatable; python -m autopilot --list-params)")
    p.add_argument("--gcs", action="append", default=[], metavar="ENDPOINT",
                   help="ground-control endpoint for the autopilot (repeatable; default udpout:127.0.0.1:14550 "
                        "and :14540; 'none' disables)")
    p.add_argument("--hil", help="HIL address (default: a free loopback UDP port)")
    p.add_argument("--gcs-key-file", metavar="FILE",
                   help="sign the ground-control link with this key file (docs/ground_control.md 'Signing')")
    p.add_argument("--hil-allow-remote", action="store_true",
                   help="allow a --hil address beyond the loopback (the simulator warns)")
    p.add_argument("--start-ned", help="initial position N,E,D in m (default 0,0,0: at the surface)")
    p.add_argument("--start-euler-deg", help="initial roll,pitch,yaw in deg")
    p.add_argument("--current-ned", help="uniform current N,E,D in m/s")
    p.add_argument("--seafloor-m", type=float, help="seafloor depth, m")
    p.add_argument("--water-density", type=float, help="water density, kg/m³ (default 1026)")
    p.add_argument("--origin", help="geodetic origin LAT,LON in deg")
    p.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help="inject an actuator or sensor fault in the simulator (repeatable; docs/faults.md), "
                        "e.g. fin_stuck:port_elevator=5@120, prop_lost@200, dropout:pressure@100-160")
    p.add_argument("--log", help="MCAP log path (default logs/<UTC>_<mission>_<vehicle>.mcap)")
    p.add_argument("--summary-json", help="also write the outcome as JSON to this path")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (on a terminal) or progress lines (elsewhere, every 10 s of wall time)")
    p.add_argument("--verbose", action="store_true", help="echo the autopilot's messages")
    live.add_argument(p)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("run", help="fly a mission end to end: simulator + autopilot, summary, exit code for CI",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    p.set_defaults(func=run)
    return p


def options_from_args(a: argparse.Namespace) -> dict[str, Any]:
    """``run_mission``'s keywords from the ``auv-sitl run`` flags (raises UsageError for a bad
    ``--check``/``--param``)."""
    from auvlink.ids import DEFAULT_GCS_ENDPOINTS as DEFAULT_ENDPOINTS

    return dict(vehicle=a.vehicle, speed=a.speed, seed=a.seed, checks=parse_key_values(a.check, "--check"),
                params=parse_key_values(a.param, "--param"), log=a.log, noise=(a.noise == "on"), truth=a.truth,
                duration_s=a.duration, max_duration_s=a.max_duration, dt_s=a.dt, param_files=a.param_file,
                vehicle_params=not a.no_vehicle_params, gcs=a.gcs or DEFAULT_ENDPOINTS, hil=a.hil,
                hil_allow_remote=a.hil_allow_remote, gcs_key_file=a.gcs_key_file,
                start_ned=a.start_ned, start_euler_deg=a.start_euler_deg, current_ned=a.current_ned,
                origin=a.origin, seafloor_m=a.seafloor_m, water_density_kg_m3=a.water_density, faults=a.fault,
                progress=not a.no_progress, verbose=a.verbose, foxglove=a.foxglove)


class Terminated(KeyboardInterrupt):
    """SIGTERM to the launcher (``timeout``, ``docker stop``, a CI job cancelled): handled as
    Ctrl-C is, both processes stopped and the log closed, and the report says so."""


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While inside, SIGTERM raises `Terminated` in the main thread (elsewhere: unchanged)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_term(_signum: int, _frame: Any) -> None:
        raise Terminated()

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run(a: argparse.Namespace) -> int:
    """``auv-sitl run``: fly, print the summary, write ``--summary-json``; the exit code."""
    preflight.check_output(a.summary_json, "--summary-json")     # before the mission flies, not after
    with sigterm_as_interrupt():
        o = run_mission(a.mission, **options_from_args(a))
    print(o.summary())
    if a.summary_json:
        with user_path(a.summary_json, "write the summary"):
            Path(a.summary_json).write_text(json.dumps(o.to_dict(), indent=2, default=float))
    return o.exit_code
