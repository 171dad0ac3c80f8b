"""The autopilot process: the :class:`Vehicle` (estimator + missions + controllers, driven only
by HIL datagrams and their ``time_usec``) and :func:`run`, the socket loop around it.

The wall clock is read only in :func:`run`, for heartbeats before the first frame and for
link-loss detection. The GCS link (``autopilot/gcs/``) uses the Vehicle's public methods and is
polled between frames, never inside :meth:`Vehicle.handle_datagram`.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Callable, Sequence

from autopilot.controllers import (
    DEG, ClosedLoopController, ControlOutput, ControllerConfig, Measurement, Targets,
    neutral_output, open_loop_output,
)
from autopilot.estimator import Estimate, Estimator, EstimatorConfig, geodetic_to_ne
from autopilot.events import ClosedLoopEvent, EventMission
from autopilot.guidance import los_heading, waypoint_reached
from autopilot.hil_link import HilSocket, decode_step, encode_heartbeat, encode_reply, make_mav
from autopilot.mixer import scale_controls
from autopilot.params import DEFAULT_SPECS, ParameterStore
from autopilot.pid import PidComponents
from autopilot.status_layout import StatusInputs, status_data

# ArduSub custom_mode numbers
MODE_STABILIZE = 0
MODE_ALT_HOLD = 2
MODE_AUTO = 3
MODE_SURFACE = 9
MODE_MANUAL = 19
MODE_NAMES: dict[int, str] = {MODE_STABILIZE: "STABILIZE", MODE_ALT_HOLD: "ALT_HOLD",
                              MODE_AUTO: "AUTO", MODE_SURFACE: "SURFACE", MODE_MANUAL: "MANUAL"}

EXIT_OK = 0
EXIT_LINK_LOST = 3
EXIT_NO_SIMULATOR = 4
EXIT_SIGINT = 130

_REPLY_CACHE = 8
_CONTROL_TOLERANCE_US = 500


@dataclass(frozen=True)
class WaypointItem:
    """A waypoint of a GCS mission: WGS84 lat/lon deg, depth m (+ down), rpm (None = CRUISE_RPM)."""

    lat_deg: float
    lon_deg: float
    depth_m: float
    rpm: float | None = None


@dataclass(frozen=True)
class VehicleSnapshot:
    """What the GCS link reports (SI units, NED/FRD; custom_mode in ArduSub numbers)."""

    time_s: float
    time_usec: int
    armed: bool
    mode: int
    pos_ned_m: tuple[float, float, float]
    depth_m: float
    depth_rate_m_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    omega_body_rad_s: tuple[float, float, float]
    v_body_m_s: tuple[float, float, float]
    v_ned_m_s: tuple[float, float, float]
    speed_m_s: float
    lat_deg: float | None
    lon_deg: float | None
    home_lat_deg: float | None
    home_lon_deg: float | None
    sensors_present: int
    sensors_health: int
    target_depth_m: float
    target_heading_rad: float
    target_rpm: float
    pid_depth: PidComponents
    pid_heading: PidComponents
    pid_roll: PidComponents
    rpm_cmd: float
    fins_rad: tuple[float, float, float, float]
    mission_kind: str
    mission_seq: int
    mission_total: int
    mission_state: str
    mission_time_s: float
    started: bool


def _stderr(line: str) -> None:
    print(f"autopilot: {line}", file=sys.stderr, flush=True)


class Vehicle:
    """The vehicle's brain. :meth:`handle_datagram` answers one simulator datagram; the rest is
    the facade the GCS link uses (snapshot, arm, set_mode, missions, params)."""

    def __init__(self, params: ParameterStore | None = None, mission: EventMission | None = None,
                 auto_arm: bool = False, origin: tuple[float, float] | None = None,
                 log: Callable[[str], None] = _stderr) -> None:
        self.params = params if params is not None else ParameterStore(DEFAULT_SPECS)
        self.log = log
        self._origin_param = origin
        self._configs_dirty = True
        self.params.subscribe(lambda _n, _v: self._mark_dirty())
        self._refresh_configs()
        self.estimator = Estimator(self._est_config)
        self.controller = ClosedLoopController(self._ctl_config)
        self._mav_out = make_mav()
        self._mav_in = make_mav()
        self._cache: OrderedDict[int, bytes] = OrderedDict()
        self._last_usec: int | None = None
        self._last_ctrl_usec: int | None = None
        self._last_hb_usec: int | None = None
        self.estimate: Estimate | None = None
        self.armed = False
        self.mode = MODE_AUTO if mission is not None else MODE_MANUAL
        self._auto_arm = auto_arm
        self._event_mission = mission
        self._waypoints: tuple[WaypointItem, ...] = ()
        self._mission_state = "ready" if mission is not None else "none"
        self._mission_start_usec: int | None = None
        self._mission_seq = -1
        self._wp_prev_ne: tuple[float, float] | None = None
        self._wp_ne: tuple[tuple[float, float], ...] = ()
        self._hold_depth_m = 0.0
        self._hold_heading_rad = 0.0
        self._targets = Targets(math.nan, math.nan, 0.0)
        self._target_ne: tuple[float, float] | None = None
        self._output = neutral_output(fin_max_deg=self._ctl_config.fin_max_deg)
        self._rpm_cmd = 0.0
        self.bad_datagrams = 0
        self.stale_datagrams = 0

    # ------------------------------------------------------------ configuration

    def _mark_dirty(self) -> None:
        self._configs_dirty = True

    def _refresh_configs(self) -> None:
        if self._configs_dirty:
            self._ctl_config = ControllerConfig.from_params(self.params)
            self._est_config = EstimatorConfig.from_params(self.params, self._origin_param)
            self._configs_dirty = False

    # ------------------------------------------------------------ HIL hot path

    @property
    def started(self) -> bool:
        """True once the first sensor frame has arrived."""
        return self._last_usec is not None

    def idle_heartbeat(self) -> bytes:
        """A HEARTBEAT datagram for the wall-clock beat before the first frame."""
        return encode_heartbeat(self._mav_out, self.armed, self.mode)

    def handle_datagram(self, data: bytes) -> bytes | None:
        """The answer datagram to one simulator datagram, or None (nothing to answer)."""
        step, reason = decode_step(data, self._mav_in)
        if step is None:
            self.bad_datagrams += 1
            if self.bad_datagrams <= 5 or self.bad_datagrams % 1000 == 0:
                self.log(f"ignored datagram #{self.bad_datagrams}: {reason}")
            return None
        if step.frame is None:
            return None
        t_us = step.frame.time_usec
        cached = self._cache.get(t_us)
        if cached is not None:
            return cached
        if self._last_usec is not None and t_us < self._last_usec:
            if not step.reset:
                self.stale_datagrams += 1
                return None
            self.log(f"simulator reset at t={t_us * 1e-6:.3f} s: estimator restarted")
            self.estimator.reset()
            self._last_ctrl_usec = self._last_hb_usec = None
            self._cache.clear()
        reply = self._new_step(step, t_us)
        self._cache[t_us] = reply
        while len(self._cache) > _REPLY_CACHE:
            self._cache.popitem(last=False)
        return reply

    def _new_step(self, step, t_us: int) -> bytes:
        self._refresh_configs()
        first = self._last_usec is None
        self._last_usec = t_us
        self.estimate = self.estimator.update(step.frame, step.gps, step.dvl, step.truth,
                                              step.altimeter, rpm=self._rpm_cmd,
                                              config=self._est_config)
        if first:
            self._capture_hold()
            if self._auto_arm and self._event_mission is not None:
                self.armed = True
                self.mode = MODE_AUTO
                self.log(f"armed at t={t_us * 1e-6:.3f} s, mission {self._event_mission.path}")

        period_us = round(1e6 / self.params.get("CTRL_RATE_HZ"))
        control_step = (self._last_ctrl_usec is None
                        or t_us - self._last_ctrl_usec >= period_us - _CONTROL_TOLERANCE_US)
        if control_step:
            dt_s = period_us * 1e-6 if self._last_ctrl_usec is None \
                else (t_us - self._last_ctrl_usec) * 1e-6
            self._last_ctrl_usec = t_us
            self._control(t_us, dt_s)

        c = self._ctl_config
        max_rpm = self.params.get("MAX_RPM")
        if self.armed:
            self._rpm_cmd = self._output.rpm
            fins = self._output.fins_rad
        else:
            self._rpm_cmd = 0.0
            fins = (0.0, 0.0, 0.0, 0.0)
        controls = scale_controls(self._rpm_cmd, fins, max_rpm, c.fin_max_deg * DEG)
        status = status_data(StatusInputs(
            mode=self.mode, armed=self.armed, mission_item=self._mission_seq,
            control_updated=control_step, estimate=self.estimate, output=self._output,
            target_depth_m=self._targets.depth_m, target_heading_rad=self._targets.heading_rad,
            target_rpm=self._targets.rpm, rpm_cmd=self._rpm_cmd, fins_rad=fins,
            target_ne=self._target_ne, mission_state=self._mission_state,
            mission_time_s=self._mission_time_s(t_us)))
        heartbeat = b""
        if self._last_hb_usec is None or t_us - self._last_hb_usec >= 1_000_000:
            self._last_hb_usec = t_us
            heartbeat = encode_heartbeat(self._mav_out, self.armed, self.mode)
        return encode_reply(self._mav_out, t_us, controls, self.armed, status, heartbeat)

    def _mission_time_s(self, t_us: int) -> float:
        if self._mission_start_usec is None:
            return -1.0
        return (t_us - self._mission_start_usec) * 1e-6

    def _measurement(self) -> Measurement:
        e = self.estimate
        assert e is not None
        return Measurement(e.depth_m, e.depth_rate_m_s, e.v_body_m_s[2], e.roll_rad, e.pitch_rad,
                           e.yaw_rad, *e.euler_rates_rad_s)

    def _closed_loop(self, targets: Targets, dt_s: float) -> None:
        self._targets = targets
        self._output = self.controller.step(targets, self._measurement(), dt_s,
                                            self._ctl_config)

    def _neutral(self, rpm: float = 0.0) -> None:
        c = self._ctl_config
        self._targets = Targets(math.nan, math.nan, rpm)
        self._output = neutral_output(c.trim_rud_deg, c.trim_elev_deg, rpm, c.fin_max_deg)

    def _control(self, t_us: int, dt_s: float) -> None:
        est = self.estimate
        assert est is not None
        self._target_ne = None
        if not self.armed:
            self._neutral()
            return
        cruise = self.params.get("CRUISE_RPM")
        if self.mode == MODE_AUTO:
            self._auto(t_us, dt_s, est)
        elif self.mode == MODE_ALT_HOLD:
            self._closed_loop(Targets(self._hold_depth_m, self._hold_heading_rad, cruise), dt_s)
        elif self.mode == MODE_STABILIZE:
            self._closed_loop(Targets(est.depth_m, self._hold_heading_rad, 0.0), dt_s)
        elif self.mode == MODE_SURFACE:
            rpm = cruise if est.depth_m > self._ctl_config.depth_db_m else 0.0
            self._closed_loop(Targets(0.0, self._hold_heading_rad, rpm), dt_s)
        else:
            self._neutral()

    def _auto(self, t_us: int, dt_s: float, est: Estimate) -> None:
        if self._mission_state == "none":
            self._neutral()
            return
        if self._mission_state == "ready":
            if self._waypoints and est.origin is None:
                self._neutral()
                return
            self._mission_state = "running"
            self._mission_start_usec = t_us
            self._mission_seq = 0
            self.controller.reset()
            if self._waypoints:
                assert est.origin is not None
                self._wp_ne = tuple(geodetic_to_ne(w.lat_deg, w.lon_deg, est.origin)
                                    for w in self._waypoints)
                self._wp_prev_ne = (est.pos_ned_m[0], est.pos_ned_m[1])
            self.log(f"mission started at t={t_us * 1e-6:.3f} s")
        if self._event_mission is not None and not self._waypoints:
            self._auto_events(t_us, dt_s, self._event_mission)
        else:
            self._auto_waypoints(t_us, dt_s, est)

    def _auto_events(self, t_us: int, dt_s: float, mission: EventMission) -> None:
        t_mission = self._mission_time_s(t_us)
        self._mission_seq = max(mission.index_at(t_mission), 0)
        event = mission.events[self._mission_seq]
        if isinstance(event, ClosedLoopEvent):
            self._closed_loop(Targets(event.depth_m, event.heading_deg * DEG, event.rpm), dt_s)
        else:
            self._targets = Targets(math.nan, math.nan, event.rpm)
            self._output = open_loop_output(event.rudder_deg, event.elevator_deg, event.rpm,
                                            self._ctl_config.fin_max_deg)
        if self._mission_state == "running" and mission.complete_at(t_mission):
            self._mission_state = "complete"
            self.log(f"mission complete at t={t_us * 1e-6:.3f} s "
                     f"(mission time {t_mission:.1f} s of {mission.duration_s:g} s)")

    def _auto_waypoints(self, t_us: int, dt_s: float, est: Estimate) -> None:
        if self._mission_state == "complete":
            self._neutral()
            return
        pos = (est.pos_ned_m[0], est.pos_ned_m[1])
        radius = self.params.get("WP_RADIUS_M")
        lookahead = self.params.get("LOS_LOOKAHEAD_M")
        assert self._wp_prev_ne is not None
        while True:
            target = self._wp_ne[self._mission_seq]
            los = los_heading(self._wp_prev_ne, target, pos, lookahead)
            if not waypoint_reached(los, radius):
                break
            self.log(f"waypoint {self._mission_seq} reached at t={t_us * 1e-6:.3f} s")
            self._wp_prev_ne = target
            self._mission_seq += 1
            if self._mission_seq >= len(self._wp_ne):
                self._mission_seq = len(self._wp_ne) - 1
                self._mission_state = "complete"
                self.log(f"mission complete at t={t_us * 1e-6:.3f} s")
                self._neutral()
                return
        wp = self._waypoints[self._mission_seq]
        rpm = self.params.get("CRUISE_RPM") if wp.rpm is None else wp.rpm
        self._closed_loop(Targets(wp.depth_m, los.heading_rad, rpm), dt_s)
        self._target_ne = target

    def _capture_hold(self) -> None:
        if self.estimate is not None:
            self._hold_depth_m = self.estimate.depth_m
            self._hold_heading_rad = self.estimate.yaw_rad

    def fail_safe(self, reason: str) -> None:
        """Disarm: zero thrust, fins neutral (the next answers carry zeros)."""
        if self.armed:
            self.log(f"fail-safe: {reason}: disarmed")
        self.armed = False
        self._neutral()

    # ------------------------------------------------------------ GCS facade

    def snapshot(self) -> VehicleSnapshot:
        """The current state for telemetry."""
        e = self.estimate
        out: ControlOutput = self._output
        origin = e.origin if e is not None else self._origin_param
        t_us = e.time_usec if e is not None else 0
        zero3 = (0.0, 0.0, 0.0)
        return VehicleSnapshot(
            time_s=t_us * 1e-6, time_usec=t_us, armed=self.armed, mode=self.mode,
            pos_ned_m=e.pos_ned_m if e else zero3, depth_m=e.depth_m if e else 0.0,
            depth_rate_m_s=e.depth_rate_m_s if e else 0.0,
            roll_rad=e.roll_rad if e else 0.0, pitch_rad=e.pitch_rad if e else 0.0,
            yaw_rad=e.yaw_rad if e else 0.0,
            omega_body_rad_s=e.omega_body_rad_s if e else zero3,
            v_body_m_s=e.v_body_m_s if e else zero3, v_ned_m_s=e.v_ned_m_s if e else zero3,
            speed_m_s=e.speed_m_s if e else 0.0,
            lat_deg=e.lat_deg if e else None, lon_deg=e.lon_deg if e else None,
            home_lat_deg=origin[0] if origin else None, home_lon_deg=origin[1] if origin else None,
            sensors_present=e.present if e else 0, sensors_health=e.health if e else 0,
            target_depth_m=self._targets.depth_m, target_heading_rad=self._targets.heading_rad,
            target_rpm=self._targets.rpm,
            pid_depth=out.depth.pid, pid_heading=out.heading.pid, pid_roll=out.roll.pid,
            rpm_cmd=self._rpm_cmd, fins_rad=out.fins_rad if self.armed else (0.0,) * 4,
            mission_kind=("waypoints" if self._waypoints else
                          self._event_mission.kind if self._event_mission else "none"),
            mission_seq=self._mission_seq, mission_total=self.mission_total,
            mission_state=self._mission_state,
            mission_time_s=self._mission_time_s(t_us) if e else -1.0,
            started=self.started,
        )

    @property
    def mission_total(self) -> int:
        if self._waypoints:
            return len(self._waypoints)
        return len(self._event_mission.events) if self._event_mission else 0

    def arm(self, armed: bool) -> tuple[bool, str]:
        """Arm or disarm; arming needs a sensor frame first."""
        if not armed:
            was = self.armed
            self.armed = False
            self._neutral()
            return True, "disarmed" if was else "already disarmed"
        if self.armed:
            return True, "already armed"
        if not self.started:
            return False, "cannot arm: no sensor data from the simulator yet"
        self.armed = True
        self.controller.reset()
        self._capture_hold()
        return True, "armed"

    def set_mode(self, custom_mode: int) -> tuple[bool, str]:
        """Switch flight mode (ArduSub custom_mode numbers)."""
        if custom_mode not in MODE_NAMES:
            return False, f"unsupported mode {custom_mode} (supported: " + ", ".join(
                f"{n} {name}" for n, name in MODE_NAMES.items()) + ")"
        if custom_mode == MODE_AUTO and self._mission_state == "none":
            return False, "cannot enter AUTO: no mission loaded"
        if custom_mode != self.mode:
            self.mode = custom_mode
            self.controller.reset()
            self._capture_hold()
        return True, f"mode {MODE_NAMES[custom_mode]}"

    def load_waypoint_mission(self, items: Sequence[WaypointItem]) -> tuple[bool, str]:
        """Replace the mission with waypoints (empty = clear); starts in AUTO at the next step."""
        max_rpm = self.params.get("MAX_RPM")
        for i, w in enumerate(items):
            if not (math.isfinite(w.lat_deg) and -90.0 < w.lat_deg < 90.0
                    and math.isfinite(w.lon_deg) and -180.0 <= w.lon_deg <= 180.0):
                return False, f"waypoint {i}: lat/lon ({w.lat_deg}, {w.lon_deg}) out of range"
            if not (math.isfinite(w.depth_m) and w.depth_m >= 0.0):
                return False, f"waypoint {i}: depth {w.depth_m} m must be >= 0"
            if w.rpm is not None and not (math.isfinite(w.rpm) and abs(w.rpm) <= max_rpm):
                return False, f"waypoint {i}: rpm {w.rpm} beyond ±{max_rpm:g}"
        self._waypoints = tuple(items)
        self._event_mission = None
        self._mission_seq = -1
        self._mission_start_usec = None
        self._mission_state = "ready" if items else "none"
        if not items and self.mode == MODE_AUTO:
            self.mode = MODE_MANUAL
        return True, f"{len(items)} waypoints loaded"

    def start_mission(self) -> tuple[bool, str]:
        """Restart the loaded mission from its first item and enter AUTO."""
        if self.mission_total == 0:
            return False, "no mission loaded"
        if self._waypoints and (self.estimate is None or self.estimate.origin is None):
            return False, "no position origin yet (need a GPS fix or --origin)"
        self._mission_state = "ready"
        self._mission_seq = -1
        self._mission_start_usec = None
        self.mode = MODE_AUTO
        return True, "mission started"


# ---------------------------------------------------------------- the process loop


class _Stop(Exception):
    pass


def run(vehicle: Vehicle, link: HilSocket, pollers: Sequence[Callable[[], None]] = (),
        startup_timeout_s: float = 0.0, recv_timeout_s: float = 0.05,
        monotonic: Callable[[], float] = time.monotonic,
        stop: threading.Event | None = None) -> int:
    """Serve the HIL link until the link is lost (exit 3), no simulator appears within
    ``startup_timeout_s`` (> 0; exit 4), SIGTERM or ``stop`` set (0), SIGINT (130)."""
    def on_term(_signum, _frame):
        raise _Stop()

    main_thread = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, on_term) if main_thread else None
    try:
        start = last_rx = monotonic()
        last_hb = -math.inf
        while stop is None or not stop.is_set():
            now = monotonic()
            if not vehicle.started:
                if now - last_hb >= 1.0:
                    link.send(vehicle.idle_heartbeat())
                    last_hb = now
                if startup_timeout_s > 0.0 and now - start > startup_timeout_s:
                    vehicle.log(f"no simulator frames within {startup_timeout_s:g} s; exiting")
                    return EXIT_NO_SIMULATOR
            data = link.recv(recv_timeout_s)
            now = monotonic()
            if data is not None:
                reply = vehicle.handle_datagram(data)
                if reply is not None:
                    link.send(reply)
                last_rx = now
            elif vehicle.started:
                timeout = vehicle.params.get("LINK_TIMEOUT_S")
                if now - last_rx > timeout:
                    vehicle.log(f"simulator link lost (no datagram for {timeout:g} s)")
                    vehicle.fail_safe("simulator link lost")
                    return EXIT_LINK_LOST
            for poll in pollers:
                try:
                    poll()
                except Exception as exc:  # a GCS fault must not stop the HIL loop
                    vehicle.log(f"GCS poll error: {type(exc).__name__}: {exc}")
        vehicle.fail_safe("stopped")
        return EXIT_OK
    except KeyboardInterrupt:
        vehicle.fail_safe("interrupted")
        return EXIT_SIGINT
    except _Stop:
        vehicle.fail_safe("terminated")
        return EXIT_OK
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, old_term)
