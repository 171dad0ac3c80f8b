"""The SITL loop: sensors → HIL datagram → lockstep/real-time reply → actuators → log → RK4 step.

One explicit loop (`SitlRunner.run`) that reads like the block diagram in docs/architecture.md.
Time is `t_k = k·h`; the wall clock is read only through `sitl.clock`. Lockstep rules: docs/hil.md.
"""

from __future__ import annotations

import enum
import functools
import json
import math
import sys
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from auvlink import signing, wire
from auvlink.status import decode_ap_status, mission_complete
from sitl.plant import actuators, dynamics
from sitl import clock
from sitl.plant import state as st
from sitl.sim.hil import codec
from sitl.sim.hil.ap_status import scaling_mismatches
from sitl.sim.hil.transport import UdpTransport
from sitl.sim.resend import ResendTimer
from sitl.sim.faults import FaultSchedule, apply_actuator_faults, apply_sensor_faults, fault_rng
from sitl.sim.throttle import with_count, worth_reporting
from sitl.plant.sensors import SensorParams, SensorRngs, initial_sensor_state, is_due, sample_sensors


class ExitStatus(enum.Enum):
    """Why a run stopped; `exit_code` is the process exit code (docs/sitl.md)."""

    COMPLETED = "completed"
    DURATION_REACHED = "duration_reached"
    AUTOPILOT_LOST = "autopilot_lost"
    NON_FINITE_STATE = "non_finite_state"
    SEAFLOOR_CONTACT = "seafloor_contact"
    INTERRUPTED = "interrupted"
    LAUNCHER_LOST = "launcher_lost"     # the launcher that started this process is gone (--parent-pid)

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self]

    @property
    def ok(self) -> bool:
        return self.exit_code == 0


EXIT_CODES = {
    ExitStatus.COMPLETED: 0,
    ExitStatus.DURATION_REACHED: 0,
    ExitStatus.AUTOPILOT_LOST: 3,
    ExitStatus.NON_FINITE_STATE: 4,
    ExitStatus.SEAFLOOR_CONTACT: 5,
    ExitStatus.LAUNCHER_LOST: 7,       # 6 is the launcher's "not as planned" (sitl.harness.launcher)
    ExitStatus.INTERRUPTED: 130,
}
EXIT_USAGE = 2  # bad files / flags / parameters (one-line error, nothing simulated)


class Mode(enum.Enum):
    LOCKSTEP = "lockstep"      # wait for the reply echoing t_k; no pacing (as fast as possible)
    REALTIME = "realtime"      # paced to wall time × speed; never waits; latest reply wins


@dataclass(frozen=True)
class RunConfig:
    """Loop settings. Times in seconds: sim time for dt, duration and the real-time link timeout
    (a dead autopilot is noticed after the same simulated time at any speed), wall time for the
    connect and lockstep reply timeouts (lockstep time stands still while it waits)."""

    dt_s: float = 0.1
    duration_s: float = 600.0
    mode: Mode = Mode.LOCKSTEP
    speed: float = 1.0
    seed: int = 0
    connect_timeout_s: float = 30.0
    reply_timeout_s: float = 0.5
    max_retries: int = 10
    link_timeout_s: float = 5.0
    heartbeat_period_s: float = 1.0
    stop_on_seafloor: bool = True
    poll_interval_s: float = 0.1

    def __post_init__(self) -> None:
        def check(name: str, ok: bool, what: str) -> None:
            if not ok:
                raise ValueError(f"{name} = {getattr(self, name)!r}: {what}")

        check("dt_s", math.isfinite(self.dt_s) and 1e-4 <= self.dt_s <= 10.0, "must be within 0.0001..10 s")
        check("duration_s", math.isfinite(self.duration_s) and self.duration_s >= 0.0, "must be finite and >= 0")
        check("speed", math.isfinite(self.speed) and self.speed > 0.0, "must be a positive factor")
        for name in ("connect_timeout_s", "reply_timeout_s", "link_timeout_s", "heartbeat_period_s",
                     "poll_interval_s"):
            check(name, math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0, "must be > 0 s")
        check("max_retries", isinstance(self.max_retries, int) and self.max_retries >= 0, "must be an integer >= 0")

    @property
    def n_steps(self) -> int:
        return int(round(self.duration_s / self.dt_s))

    def to_dict(self) -> dict[str, Any]:
        return {"dt_s": self.dt_s, "duration_s": self.duration_s, "mode": self.mode.value, "speed": self.speed,
                "seed": self.seed, "connect_timeout_s": self.connect_timeout_s,
                "reply_timeout_s": self.reply_timeout_s, "max_retries": self.max_retries,
                "link_timeout_s": self.link_timeout_s, "heartbeat_period_s": self.heartbeat_period_s,
                "stop_on_seafloor": self.stop_on_seafloor}


@dataclass
class LinkStats:
    """HIL link counters for the run summary."""

    tx: int = 0
    rx: int = 0
    resends: int = 0
    copies: int = 0         # steps sent twice at once on a link measured lossy (`sitl.sim.resend`)
    stale: int = 0          # replies echoing an earlier step (duplicates, late answers)
    future: int = 0         # replies echoing a step not yet sent
    malformed: int = 0      # undecodable or foreign datagrams
    bad_signature: int = 0  # of those: unsigned, wrongly signed or replayed on a signed link
    heartbeats: int = 0
    nan_controls: int = 0
    clipped_controls: int = 0

    def to_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class RunResult:
    status: ExitStatus
    reason: str
    steps: int                       # physics steps taken
    t_end_s: float                   # sim time of the final state
    final_state: np.ndarray
    stats: LinkStats
    wall_s: float = 0.0              # wall time from step 0 to the end (connect wait excluded)

    @property
    def exit_code(self) -> int:
        return self.status.exit_code


class RunLogLike(Protocol):
    def log_state(self, step: int, t_s: float, x: np.ndarray, accel_body: np.ndarray, euler_rad: Any,
                  depth_m: float, lat_deg: float, lon_deg: float, vel_ned: np.ndarray) -> None: ...
    def log_forces(self, step: int, t_s: float, forces: Any) -> None: ...
    def log_actuators(self, step: int, t_s: float, controls: Sequence[float] | None, mode: int, flags: int,
                      commanded: np.ndarray, applied: np.ndarray) -> None: ...
    def log_sensors(self, step: int, t_s: float, sensors: Any) -> None: ...   # a mapping, or a SensorFrame
    def log_mavlink(self, t_s: float, direction: str, link: str, datagram: bytes) -> None: ...
    def log_autopilot_status(self, step: int, t_s: float, fields: Mapping[str, float]) -> None: ...
    def log_event(self, t_s: float, level: str, text: str) -> None: ...
    def write_until(self, busy: Callable[[], bool]) -> bool: ...
    def close(self, result: Mapping[str, str]) -> None: ...


class NullLog:
    """A RunLog that records nothing (benchmarks, dry runs)."""

    def __getattr__(self, name: str) -> Callable[..., None]:
        return lambda *a, **k: None

    def write_until(self, busy: Callable[[], bool]) -> bool:
        return False


def run_metadata(params: Any, env: Any, sensor_params: SensorParams, config: RunConfig, x0: np.ndarray,
                 hil_address: str, faults: FaultSchedule | None = None) -> dict[str, str]:
    """The `sitl.run` metadata record: everything `resim` needs to rebuild the run (values are JSON)."""
    extra = {"faults": json.dumps(faults.to_json_list())} if faults else {}
    return extra | {
        "vehicle": str(params.name),
        "vehicle_source": str(params.source),
        "dt_s": json.dumps(config.dt_s),
        "duration_s": json.dumps(config.duration_s),
        "seed": str(config.seed),
        "mode": config.mode.value,
        "speed": json.dumps(config.speed),
        "noise": "on" if sensor_params.noise else "off",
        "hil": hil_address,
        "environment": json.dumps(env.to_dict(), sort_keys=True),
        "initial_state": json.dumps([float(v) for v in x0]),
        "initial_actuators": json.dumps([0.0] * st.NU_INPUT),
        "sensor_params": json.dumps(sensor_params.to_dict(), sort_keys=True),
        "config": json.dumps(config.to_dict(), sort_keys=True),
    }


def _finite(a: np.ndarray) -> bool:
    """All entries finite (for the loop's short vectors cheaper than ``np.isfinite(a).all()``)."""
    return all(map(math.isfinite, a.tolist()))


class _Stop(Exception):
    def __init__(self, status: ExitStatus, reason: str) -> None:
        super().__init__(reason)
        self.status = status
        self.reason = reason


StopRun = _Stop   # a `stop` callable may raise it to end the run with its own status and reason


@dataclass
class _Loop:
    """What one run carries from step to step (times s, state as in `sitl.plant.state`)."""

    h: float                      # step, s
    dt_us: int
    current_zero: bool
    hpa_to_m: float
    rngs: SensorRngs
    sensor_state: Any
    x: np.ndarray
    act: np.ndarray               # actuator state
    applied: np.ndarray           # what acts on the vehicle (after actuator faults)
    fault_events: list[Any]
    frng: Any
    pacer: clock.Pacer | None     # real time only
    latest: codec.Reply | None = None
    k: int = 0
    final_logged: bool = False
    wall_start: float | None = None


class SitlRunner:
    """Runs one simulation against an autopilot on `transport`.

    `stop()` is polled at least every `config.poll_interval_s` of wall time (signal handlers set it).
    `warn` receives rate-limited one-line warnings (default: stderr).
    """

    def __init__(self, params: Any, env: Any, sensor_params: SensorParams, config: RunConfig,
                 transport: UdpTransport, log: RunLogLike | None = None, *, x0: np.ndarray | None = None,
                 stop: Callable[[], bool] = lambda: False, warn: Callable[[str], None] | None = None,
                 now_fn: clock.NowFn = clock.monotonic, sleep_fn: clock.SleepFn = clock.sleep,
                 faults: FaultSchedule | None = None, hil_key: bytes | None = None) -> None:
        self.params = params
        self.faults = faults if faults else None  # docs/faults.md; None = the fault-free hot path
        self.env = env
        self.sp = sensor_params
        self.cfg = config
        self.transport = transport
        self.log: RunLogLike = log if log is not None else NullLog()
        self._recording = not isinstance(self.log, NullLog)   # else no step records are built at all
        self.x0 = np.array(st.make_state() if x0 is None else x0, dtype=float)
        self.stop = stop
        self.warn_fn = warn if warn is not None else (lambda text: print(f"auv-sitl: {text}", file=sys.stderr))
        self.now_fn = now_fn
        self.sleep_fn = sleep_fn
        self.stats = LinkStats()
        self.tx_mav = codec.make_mav()
        self.rx_mav = codec.make_mav()
        self.signed = hil_key is not None   # docs/hil.md "Signing": only the key's holder is the peer
        if hil_key is not None:
            signing.enable(self.tx_mav, hil_key, timestamp=signing.signing_timestamp(clock.unix_time_s()))
            self.rx_mav.signing = self.tx_mav.signing   # one signing state, as one pymavlink link has
        self._warn_counts: dict[str, int] = {}
        self._t_s = 0.0
        self._last_valid_rx_t_s = 0.0   # sim time of the last valid datagram (real-time link timeout)
        self._replied_once = False
        self._pending_log: Callable[[], None] | None = None   # step k's records, written while k+1 is answered
        self._mavlink_log: list[tuple[float, str, bytes]] = []  # HIL datagrams (t s, tx/rx) not yet logged
        self._scaling_checked = False   # the autopilot's HIL scaling against the vehicle, once
        self._resend = ResendTimer(config.reply_timeout_s)   # lockstep resends on the measured round trip

    # -- helpers -------------------------------------------------------------------------------
    def _warn(self, kind: str, text: str, level: str = "warning") -> None:
        """Throttled by count per kind (`sitl.sim.throttle`): deterministic logs."""
        n = self._warn_counts.get(kind, 0) + 1
        self._warn_counts[kind] = n
        if worth_reporting(n):
            line = with_count(text, n)
            self.log.log_event(self._t_s, level, line)
            self.warn_fn(line)

    @property
    def sim_time_s(self) -> float:
        """Simulation time of the step in progress, s (for progress reports)."""
        return self._t_s

    def _check_stop(self) -> None:
        if self.stop():
            raise _Stop(ExitStatus.INTERRUPTED, f"interrupted at t={self._t_s:.3f} s")

    def _flush_pending(self) -> None:
        """Write the deferred records of the previous step (see ``run``)."""
        write, self._pending_log = self._pending_log, None
        if write is not None:
            write()

    def _take_datagrams(self) -> list[tuple[float, str, bytes]]:
        """The HIL datagrams sent and received since the last call, for the deferred log."""
        datagrams, self._mavlink_log = self._mavlink_log, []
        return datagrams

    def _log_datagrams(self, datagrams: Sequence[tuple[float, str, bytes]]) -> None:
        for t_s, direction, data in datagrams:
            self.log.log_mavlink(t_s, direction, "hil", data)

    def _send(self, datagram: bytes) -> None:
        if self.transport.send(datagram):
            self.stats.tx += 1
            self._mavlink_log.append((self._t_s, "tx", datagram))

    def _send_again(self, datagram: bytes) -> bytes:
        """Send a step's datagram once more (a resend or a redundant copy); on a signed link the
        same frames signed afresh, since a byte-for-byte copy is a replay. Returns what was sent."""
        if self.signed:
            datagram = wire.resign(datagram, self.tx_mav.signing)
        self._send(datagram)
        return datagram

    def _receive(self, timeout_s: float) -> codec.Reply | None:
        """One datagram → a decoded reply (peer learned), or None (nothing / malformed) after
        `timeout_s`. Until a datagram is there or the time is up, the log's handed-over steps are
        written, a record at a time; the receive then waits for what is left of the time."""
        if self._recording:
            until_s = self.now_fn() + timeout_s
            if self.log.write_until(lambda: self.transport.has_datagram() or self.now_fn() >= until_s):
                timeout_s = until_s - self.now_fn()
        dg = self.transport.recv(min(timeout_s, self.cfg.poll_interval_s))
        if dg is None:
            return None
        self.stats.rx += 1
        self._mavlink_log.append((self._t_s, "rx", dg.data))
        reply, reason = codec.decode_reply(dg.data, self.rx_mav)
        if reply is None:
            self.stats.malformed += 1
            if reason.startswith(wire.BAD_SIGNATURE):
                self.stats.bad_signature += 1
            self._warn("malformed", f"ignored datagram from {dg.source[0]}:{dg.source[1]}: {reason}")
            return None
        self.transport.set_peer(dg.source)
        self._last_valid_rx_t_s = self._t_s
        if reply.heartbeat:
            self.stats.heartbeats += 1
        if reply.mavlink1:
            self._warn("mavlink1", f"MAVLink 1 frame from {dg.source[0]}:{dg.source[1]} accepted "
                                   f"(the HIL link is MAVLink 2)")
        return reply

    def _classify(self, reply: codec.Reply, t_us: int) -> bool:
        """True when `reply` answers step `t_us`; counts and warns about the others."""
        if reply.time_usec is None:
            return False
        if reply.time_usec == t_us:
            return True
        if reply.time_usec < t_us:
            self.stats.stale += 1
            self._warn("stale", f"ignored stale reply time_usec={reply.time_usec} while waiting for {t_us}")
        else:
            self.stats.future += 1
            self._warn("future", f"ignored reply from the future time_usec={reply.time_usec} "
                                 f"while waiting for {t_us}")
        return False

    # -- connection and the two clocks ---------------------------------------------------------
    def _await_peer(self) -> None:
        """Before step 0: wait for the autopilot's first datagram (it heart-beats first)."""
        if self.transport.peer is not None:
            return
        host, port = self.transport.address
        deadline = clock.Deadline(self.cfg.connect_timeout_s, self.now_fn)
        while self.transport.peer is None:
            self._check_stop()
            if deadline.expired():
                refused = (f"; {self.stats.bad_signature} datagram(s) refused for their signature "
                           f"(is the autopilot given the same HIL key?)" if self.stats.bad_signature else "")
                raise _Stop(ExitStatus.AUTOPILOT_LOST,
                            f"no {'signed ' if self.signed else ''}datagram from an autopilot on udp:{host}:{port} "
                            f"within {self.cfg.connect_timeout_s:g} s (connect timeout){refused}")
            self._receive(deadline.remaining_s())

    def _exchange_lockstep(self, k: int, t_us: int, datagram: bytes) -> codec.Reply:
        """Send step k and wait for the reply echoing t_k; resend on the adaptive timeout
        (`sitl.sim.resend`: from the measured round trip, doubling per resend, at most the reply
        timeout) byte for byte, or re-signed; lost after reply_timeout × (max_retries + 1).
        The wall clock is read once per pass (the deadlines are absolute times)."""
        first = not self._replied_once
        budget_s = self.cfg.connect_timeout_s if first else self.cfg.reply_timeout_s * (self.cfg.max_retries + 1)
        sent_at = self.now_fn()
        give_up_at, resend_at = sent_at + budget_s, sent_at + self._resend.timeout_s(0)
        self._send(datagram)
        if self._resend.redundant and not first:
            datagram = self._send_again(datagram)
            self.stats.copies += 1
        self._flush_pending()  # the previous step's log, written while the autopilot computes
        tries = 1
        while True:
            self._check_stop()
            now = self.now_fn()
            if now >= give_up_at:
                what = "first reply (connect timeout)" if first else f"reply after {tries} tries"
                raise _Stop(ExitStatus.AUTOPILOT_LOST,
                            f"no HIL_ACTUATOR_CONTROLS for step {k} (time_usec={t_us}): {what}, "
                            f"{budget_s:g} s of wall time")
            if now >= resend_at:
                datagram = self._send_again(datagram)
                tries += 1
                self.stats.resends += 1
                self._warn("resend", f"resent step {k} (time_usec={t_us}), try {tries}")
                resend_at = now + self._resend.timeout_s(tries - 1)
            # waits in whole ms (a resend at most 1 ms late): the socket's timeout rarely changes
            reply = self._receive(math.ceil((min(resend_at, give_up_at) - now) * 1e3) * 1e-3)
            if reply is not None and self._classify(reply, t_us):
                if tries == 1 and not first:
                    self._resend.sample(self.now_fn() - sent_at)   # Karn: only unambiguous round trips
                if not first:
                    self._resend.step_done(resent=tries > 1)
                self._replied_once = True
                return reply

    def _exchange_realtime(self, k: int, t_us: int, datagram: bytes, pacer: clock.Pacer,
                           latest: codec.Reply | None) -> codec.Reply | None:
        """Send step k, take replies until step k+1 is due on the wall clock; latest answer wins."""
        self._send(datagram)
        self._flush_pending()
        t_next = (k + 1) * self.cfg.dt_s
        while True:
            self._check_stop()
            remaining = pacer.remaining_s(t_next)
            reply = self._receive(remaining)  # when late (remaining 0): drain what has arrived
            if reply is None:
                if remaining <= 0.0:
                    break
                continue
            if reply.time_usec is None:
                continue
            if reply.time_usec > t_us:
                self.stats.future += 1
                continue
            if latest is None or latest.time_usec is None or reply.time_usec >= latest.time_usec:
                if latest is not None and reply.time_usec == latest.time_usec:
                    self.stats.stale += 1
                latest = reply
        if self._t_s - self._last_valid_rx_t_s > self.cfg.link_timeout_s:
            raise _Stop(ExitStatus.AUTOPILOT_LOST,
                        f"no valid datagram from the autopilot for {self.cfg.link_timeout_s:g} s of simulated time "
                        f"(real-time mode ×{self.cfg.speed:g}, step {k})")
        return latest

    # -- controls ------------------------------------------------------------------------------
    def _normalized(self, reply: codec.Reply | None) -> tuple[list[float], Sequence[float] | None, int, int]:
        """HIL controls[0:5] when armed (zeros when disarmed or no reply yet), with warnings."""
        if reply is None or reply.time_usec is None:
            return [0.0] * st.NU_INPUT, None, 0, 0
        values = [float(v) for v in reply.controls[: st.NU_INPUT]] if reply.armed else [0.0] * len(
            reply.controls[: st.NU_INPUT])
        if any(v != v for v in values):
            self.stats.nan_controls += 1
            self._warn("nan", f"NaN in HIL controls at time_usec={reply.time_usec}: treated as 0")
        elif any(abs(v) > 1.0 for v in values):
            self.stats.clipped_controls += 1
            self._warn("clip", f"HIL controls outside -1..1 at time_usec={reply.time_usec}: clipped")
        return values, reply.controls, reply.mode, reply.flags

    # -- the loop ------------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Run until completion, duration, loss, non-finite state, seafloor contact or interrupt."""
        loop = self._new_loop()
        status, reason = ExitStatus.DURATION_REACHED, f"duration {self.cfg.duration_s:g} s reached"
        crashed = ""
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # checked explicitly
                try:
                    status, reason = self._steps(loop)
                except _Stop as stop:
                    status, reason = stop.status, stop.reason
                except KeyboardInterrupt:
                    status, reason = ExitStatus.INTERRUPTED, f"interrupted at t={self._t_s:.3f} s"
                except BaseException as exc:
                    crashed = f"internal error at step {loop.k}: {type(exc).__name__}: {exc}"
                    raise
                finally:
                    self._log_end(loop)
        finally:
            result = self._close(loop, status, crashed or reason, crashed)
        return result

    def _new_loop(self) -> _Loop:
        """The loop's state before step 0: seeded sensor noise, the initial state, no actuation."""
        cfg, env, faults = self.cfg, self.env, self.faults
        rngs = SensorRngs.spawn(np.random.default_rng(cfg.seed))
        zeros = np.zeros(st.NU_INPUT)
        return _Loop(
            h=cfg.dt_s, dt_us=round(cfg.dt_s * 1e6), current_zero=env.current.is_zero,
            hpa_to_m=100.0 / (env.rho_kg_m3 * env.g_m_s2), rngs=rngs,
            sensor_state=initial_sensor_state(self.sp, rngs), x=self.x0.copy(), act=zeros, applied=zeros,
            fault_events=faults.transitions() if faults else [], frng=fault_rng(cfg.seed) if faults else None,
            pacer=clock.Pacer(cfg.speed, self.now_fn, self.sleep_fn) if cfg.mode is Mode.REALTIME else None)

    def _steps(self, loop: _Loop) -> tuple[ExitStatus, str]:
        """Steps 0..n−1: sense → exchange → actuate → integrate → record → advance; the end status
        (a `_Stop` for the abnormal ends)."""
        self._warm_up(loop)
        self._await_peer()
        if self.signed:   # our first frame to the autopilot: a new stream for it, so not far behind its clock
            signing.catch_up(self.tx_mav, signing.signing_timestamp(clock.unix_time_s()))
        loop.wall_start = self.now_fn()
        if loop.pacer is not None:
            loop.pacer.start(0.0)
        while loop.k < self.cfg.n_steps:
            k = loop.k
            t = k * loop.h
            self._t_s = t
            t_us = round(t * 1e6)
            self._check_stop()
            xs, x_dot_now, f_body, frame = self._sense(loop, k, t, t_us)
            datagram, lat, lon, vel_ned = self._step_datagram(loop, t_us, xs, x_dot_now, f_body, frame)
            reply = self._exchange(loop, k, t_us, datagram)
            controls, mode, flags, commanded = self._actuate(loop, t_us, reply)
            x_next, ev = self._integrate(loop, k, t)
            ap_status = self._record(loop, k, t, t_us, ev, xs[2], lat, lon, vel_ned, controls, mode, flags,
                                     commanded, frame, reply)
            end = self._advance(loop, k, t, x_next, ap_status)
            if end is not None:
                return end
        return ExitStatus.DURATION_REACHED, f"duration {self.cfg.duration_s:g} s reached"

    def _warm_up(self, loop: _Loop) -> None:
        """Run the step's kernels once on the initial state, results dropped (pure functions), so
        that numba's start-up and the kernels' loading — or, with an empty cache, their
        compilation (≈ 13 s CPU) — happen before the autopilot is waited for, not between two
        of its frames (where a compile outlasts its LINK_TIMEOUT_S on a loaded machine)."""
        x, u = loop.x, loop.applied
        dynamics.sensor_path(x, u, self.params, self.env)
        actuators.actuator_step(loop.act, u, loop.h, self.params)
        dynamics.step_with_evaluation(0.0, x, u, loop.h, self.params, self.env)
        st.R_nb(x)
        codec.warm_up()

    # -- the steps of one loop pass, in order
    def _sense(self, loop: _Loop, k: int, t: float, t_us: int) -> tuple[list[float], np.ndarray, np.ndarray, Any]:
        """Sensors from the truth state, accelerations with the actuators held so far (faults applied):
        (state as floats, ẋ, specific force body m/s², the sensor frame)."""
        xs = loop.x.tolist()
        x_dot_now, f_body = dynamics.sensor_path(loop.x, loop.applied, self.params, self.env)
        if not _finite(f_body):
            raise _Stop(ExitStatus.NON_FINITE_STATE, f"non-finite accelerations at step {k} "
                                                    f"(t={t:.3f} s)")
        frame, loop.sensor_state = sample_sensors(k, t, loop.h, loop.x, f_body, self.env, self.sp,
                                                  loop.sensor_state, loop.rngs)
        if self.faults is not None:
            while loop.fault_events and loop.fault_events[0][0] <= t_us:
                self.log.log_event(t, "warning", loop.fault_events.pop(0)[1])
            frame = apply_sensor_faults(frame, t_us, self.faults, loop.frng, loop.hpa_to_m)
        return xs, x_dot_now, f_body, frame

    def _step_datagram(self, loop: _Loop, t_us: int, xs: list[float], x_dot_now: np.ndarray, f_body: np.ndarray,
                       frame: Any) -> tuple[bytes, float, float, np.ndarray]:
        """Step k's HIL datagram (sensors, truth, a HEARTBEAT when due), with lat, lon deg and v_ned m/s."""
        x, env = loop.x, self.env
        lat, lon, _alt = env.ned_to_geodetic(xs)
        vel_ned = x_dot_now[0:3]  # R_nb v_body
        if loop.current_zero:
            speed_water = math.sqrt(xs[7] * xs[7] + xs[8] * xs[8] + xs[9] * xs[9])
        else:
            v_water = x[st.VEL] - st.R_nb(x).T @ env.current.ned_at(xs[2])
            speed_water = float(np.linalg.norm(v_water))
        truth = codec.Truth(x[st.QUAT], x[st.OMEGA], lat, lon, -xs[2], vel_ned, speed_water, f_body)
        heartbeat = is_due(t_us, loop.dt_us, 1.0 / self.cfg.heartbeat_period_s)
        return codec.encode_step(frame, truth, self.tx_mav, heartbeat=heartbeat), lat, lon, vel_ned

    def _exchange(self, loop: _Loop, k: int, t_us: int, datagram: bytes) -> codec.Reply | None:
        """The autopilot's answer: lockstep waits for the echo of t_k, real time never waits."""
        if loop.pacer is None:
            return self._exchange_lockstep(k, t_us, datagram)
        loop.latest = self._exchange_realtime(k, t_us, datagram, loop.pacer, loop.latest)
        return loop.latest

    def _actuate(self, loop: _Loop, t_us: int, reply: codec.Reply | None
                 ) -> tuple[Sequence[float] | None, int, int, np.ndarray]:
        """Controls → commanded → applied actuators (rate limits, lags, faults):
        (raw controls, mode, flags, commanded)."""
        norm, controls, mode, flags = self._normalized(reply)
        commanded = actuators.commanded_from_normalized(norm, self.params)
        loop.applied = loop.act = actuators.actuator_step(loop.act, commanded, loop.h, self.params)
        if self.faults is not None:
            loop.act, loop.applied = apply_actuator_faults(loop.act, t_us, self.faults)
        return controls, mode, flags, commanded

    def _integrate(self, loop: _Loop, k: int, t: float) -> tuple[np.ndarray, Any]:
        """The RK4 step; its first stage is exactly evaluate(t, x, applied), logged for step k."""
        x_next, ev = dynamics.step_with_evaluation(t, loop.x, loop.applied, loop.h, self.params, self.env)
        if not (_finite(ev.x_dot) and _finite(ev.forces.total)):
            raise _Stop(ExitStatus.NON_FINITE_STATE, f"non-finite forces/derivatives at step {k} "
                                                    f"(t={t:.3f} s)")
        return x_next, ev

    def _record(self, loop: _Loop, k: int, t: float, t_us: int, ev: Any, down_m: float, lat: float,
                lon: float, vel_ned: np.ndarray, controls: Sequence[float] | None, mode: int, flags: int,
                commanded: np.ndarray, frame: Any, reply: codec.Reply | None) -> Sequence[float] | None:
        """Step k's log records (its HIL datagrams both ways first), deferred until step k+1's
        datagram is sent, so that the log is written while the autopilot computes its answer
        (every exit path flushes it); none without a log. The HIL scaling is checked on the first
        AP_STATUS. Returns this step's AP_STATUS (or None)."""
        ap_status = reply.ap_status if (reply is not None and reply.ap_status is not None
                                        and reply.time_usec == t_us) else None
        datagrams = self._take_datagrams()
        if self._recording:
            self._pending_log = functools.partial(
                self._log_step, datagrams, k, t, loop.x, ev, down_m, lat, lon, vel_ned, controls, mode,
                flags, commanded, loop.applied, frame, ap_status)
        if ap_status is not None and not self._scaling_checked:
            self._scaling_checked = True
            fins_deg = [math.degrees(f.max_deflection_rad) for f in self.params.fins]
            for line in scaling_mismatches(ap_status, float(self.params.propeller.max_rpm), fins_deg):
                self._warn("scaling", line)
        return ap_status

    def _advance(self, loop: _Loop, k: int, t: float, x_next: np.ndarray,
                 ap_status: Sequence[float] | None) -> tuple[ExitStatus, str] | None:
        """Take the new state (checked finite); the end status when the mission is complete or the
        hull touches the seafloor, else None."""
        ap_done = ap_status is not None and mission_complete(ap_status)
        if not _finite(x_next):
            loop.final_logged = True  # the last finite state is already logged
            raise _Stop(ExitStatus.NON_FINITE_STATE,
                        f"non-finite state after step {k} (t={t:.3f} s -> {t + loop.h:.3f} s)")
        loop.x = x_next
        loop.k = k + 1
        self._t_s = loop.k * loop.h
        if ap_done:
            return ExitStatus.COMPLETED, f"autopilot reported mission complete at t={t:.3f} s"
        if self.cfg.stop_on_seafloor and self._on_seafloor(loop.x):
            return (ExitStatus.SEAFLOOR_CONTACT,
                    f"hull touched the seafloor at {self.env.seafloor_depth_m:g} m "
                    f"(depth {st.depth_m(loop.x):.3f} m, t={loop.k * loop.h:.3f} s)")
        return None

    # -- the end of a run
    def _log_end(self, loop: _Loop) -> None:
        """The deferred records of the last step, the datagrams after it, then the final state
        (unless non-finite)."""
        self._flush_pending()
        self._log_datagrams(self._take_datagrams())
        if not loop.final_logged and np.all(np.isfinite(loop.x)):
            self._log_final_state(loop.k, loop.x, loop.applied)

    def _close(self, loop: _Loop, status: ExitStatus, reason: str, crashed: str) -> RunResult:
        """The end event, the result and the log's closing metadata."""
        self.log.log_event(self._t_s, "info" if status.ok and not crashed else "error",
                           f"{status.value}: {reason}")
        wall_s = 0.0 if loop.wall_start is None else self.now_fn() - loop.wall_start
        result = RunResult(status, reason, loop.k, loop.k * loop.h, loop.x, self.stats, wall_s)
        meta = self.result_metadata(result)
        if crashed:
            meta["status"] = "error"
        self.log.close(meta)
        return result

    def _log_step(self, datagrams: Sequence[tuple[float, str, bytes]], k: int, t: float, x: np.ndarray, ev: Any,
                  down_m: float, lat: float, lon: float,
                  vel_ned: np.ndarray, controls: Sequence[float] | None, mode: int, flags: int,
                  commanded: np.ndarray, applied: np.ndarray, frame: Any, ap_status: Sequence[float] | None) -> None:
        """Step k's records: its HIL datagrams, truth state, forces, actuators, sensors and the
        autopilot's status."""
        self._log_datagrams(datagrams)
        log = self.log
        log.log_state(k, t, x, ev.accel_body, st.euler_rad(x), down_m, lat, lon, vel_ned)
        log.log_forces(k, t, ev.forces)
        log.log_actuators(k, t, controls, mode, flags, commanded, applied)
        log.log_sensors(k, t, frame)     # RunLog calls frame.to_log() off the simulator's thread
        if ap_status is not None:
            log.log_autopilot_status(k, t, decode_ap_status(ap_status))

    def _on_seafloor(self, x: np.ndarray) -> bool:
        return st.depth_m(x) + float(self.params.hull_radius_m) > self.env.seafloor_depth_m

    def _log_final_state(self, k: int, x: np.ndarray, applied: np.ndarray) -> None:
        """The state the run ended in (no sensors or actuators belong to it)."""
        t = k * self.cfg.dt_s
        try:
            ev = dynamics.evaluate(t, x, applied, self.params, self.env)
            accel = ev.accel_body if np.all(np.isfinite(ev.accel_body)) else np.zeros(6)
        except Exception:  # the final record must not hide the real reason the run stopped
            accel = np.zeros(6)
        lat, lon, _ = self.env.ned_to_geodetic(x[st.POS])
        self.log.log_state(k, t, x, accel, st.euler_rad(x), st.depth_m(x), lat, lon, st.vel_ned(x))

    def result_metadata(self, result: RunResult) -> dict[str, str]:
        out = {"status": result.status.value, "reason": result.reason, "exit_code": str(result.exit_code),
               "steps": str(result.steps), "t_end_s": json.dumps(result.t_end_s),
               "wall_time_s": f"{result.wall_s:.3f}"}
        out.update({f"link_{k}": str(v) for k, v in result.stats.to_dict().items()})
        return out
