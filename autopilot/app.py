"""The autopilot process: the :class:`Vehicle` and :func:`run`, the socket loop around it.

The Vehicle is the façade of the parts (docs/autopilot.md): the HIL step protocol
(``autopilot.hil.step``) drives it once per simulator frame — sense (the estimator and the
sensor fail-safes, ``autopilot.failsafe``), control (the flight mode's or the mission's command,
``autopilot.modes``, ``autopilot.mission.runner``, into the closed-loop controller) and actuation
(scaled HIL controls and the AP_STATUS row); the ground-control link (``autopilot/gcs/``) uses its
public methods (``autopilot.gcs.interface.VehicleInterface``) between frames, never inside
:meth:`Vehicle.handle_datagram`.

The wall clock is read only by the socket loop of :func:`run`, for heartbeats before the first
frame, link-loss detection and GCS deadlines.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections import deque
from typing import Callable, Protocol, Sequence

from autopilot.control.controllers import (
    DEG, ClosedLoopController, ControllerConfig, Measurement, Targets, neutral_output,
    open_loop_output,
)
from auvlink.controls import scale_controls
from autopilot.failsafe import SensorWatch
from auvlink.process import ParentWatch
from auvlink.signing import signing_timestamp
from autopilot.gcs.interface import (
    MAV_STATE_ACTIVE, MAV_STATE_BOOT, MAV_STATE_STANDBY, MISSION_STATE_ACTIVE, MISSION_STATE_COMPLETE,
    MISSION_STATE_NO_MISSION, MISSION_STATE_NOT_STARTED, MISSION_STATE_PAUSED, PID_AXIS_POS_DOWN,
    PID_AXIS_ROLL, PID_AXIS_YAW, SENSOR_ATTITUDE_STABILIZATION, SENSOR_MOTOR_OUTPUTS,
    SENSOR_XY_POSITION_CONTROL, SENSOR_YAW_POSITION, SENSOR_Z_ALTITUDE_CONTROL, SEVERITY_CRITICAL,
    SEVERITY_INFO, GPS_FIX_TYPE_3D_FIX, GPS_FIX_TYPE_NO_FIX, GPS_FIX_TYPE_NO_GPS, SENSOR_GPS, PidTerms, StatusText,
    VehicleSnapshot,
)
from autopilot.hil.link import HilSocket, StepInput
from autopilot.hil.messages import GpsFix, SensorFrame
from autopilot.hil.status_layout import MISSION_STATE_CODES, StatusInputs, status_data
from autopilot.hil.step import HilStepper
from autopilot.mission.events import EventMission
from autopilot.mission.executor import NavCommand, NavConfig
from autopilot.mission.runner import MissionCommand, MissionRunner, MissionState, OpenLoopCommand
from autopilot.mission.waypoints import MissionItem, MissionItemError, check_mission_range, validate_mission
from autopilot.modes import (
    MODE_ALT_HOLD, MODE_AUTO, MODE_MANUAL, MODE_NAMES, MODE_STABILIZE, MODE_SURFACE, Hold, hold_command,
)
from autopilot.navigation.estimator import Estimate, Estimator, EstimatorConfig
from autopilot.params import DEFAULT_SPECS, ParameterStore

__all__ = ["EXIT_LAUNCHER_LOST", "EXIT_LINK_LOST", "EXIT_NO_SIMULATOR", "EXIT_OK", "EXIT_SIGINT", "MODE_ALT_HOLD", "MODE_AUTO",
           "MODE_MANUAL", "MODE_NAMES", "MODE_STABILIZE", "MODE_SURFACE", "GcsService", "Vehicle", "run"]

EXIT_OK = 0
EXIT_LINK_LOST = 3
EXIT_NO_SIMULATOR = 4
EXIT_LAUNCHER_LOST = 5
EXIT_SIGINT = 130
PARENT_CHECK_S = 0.2      # wall seconds between checks that the launcher is still there

_TEXT_HISTORY = 16
_CONTROL_SENSORS = (SENSOR_ATTITUDE_STABILIZATION | SENSOR_YAW_POSITION | SENSOR_Z_ALTITUDE_CONTROL
                    | SENSOR_XY_POSITION_CONTROL | SENSOR_MOTOR_OUTPUTS)
# the mission state as AP_STATUS carries it (docs/hil.md) and as MISSION_CURRENT reports it
_AP_STATUS_CODE = {s: MISSION_STATE_CODES[s.name.lower()] for s in MissionState}
_MAVLINK_MISSION_STATE = {MissionState.NONE: MISSION_STATE_NO_MISSION,
                          MissionState.READY: MISSION_STATE_NOT_STARTED,
                          MissionState.COMPLETE: MISSION_STATE_COMPLETE}


def _stderr(line: str) -> None:
    print(f"autopilot: {line}", file=sys.stderr, flush=True)


class Vehicle:
    """The vehicle's brain. :meth:`handle_datagram` answers one simulator datagram; the rest is
    the facade the GCS link uses (``autopilot.gcs.interface.VehicleInterface``)."""

    def __init__(self, params: ParameterStore | None = None, mission: EventMission | None = None,
                 auto_arm: bool = False, origin: tuple[float, float] | None = None,
                 log: Callable[[str], None] = _stderr,
                 waypoints: Sequence[MissionItem] = ()) -> None:
        self.params = params if params is not None else ParameterStore(DEFAULT_SPECS)
        self.log = log
        self._origin_param = origin
        self._configs_dirty = True
        self.params.subscribe(lambda _n, _v: self._mark_dirty())
        self._refresh_configs()
        self.estimator = Estimator(self._est_config)
        self.controller = ClosedLoopController(self._ctl_config)
        self._hil = HilStepper(self, log)
        self._last_frame: SensorFrame | None = None
        self._last_gps: GpsFix | None = None
        self._intended_mode: int | None = None        # the mode last commanded by a GCS
        self.estimate: Estimate | None = None
        self.armed = False
        self._auto_arm = auto_arm
        self._texts: deque[StatusText] = deque(maxlen=_TEXT_HISTORY)
        self._text_seq = 0
        self.mission = MissionRunner(self._say)
        self._sensors = SensorWatch()
        self._hold = Hold()
        self.mode = MODE_MANUAL
        self._load_startup_mission(mission, waypoints)
        self._targets = Targets(math.nan, math.nan, 0.0)
        self._target_ne: tuple[float, float] | None = None
        self._output = neutral_output(fin_max_deg=self._ctl_config.fin_max_deg)
        self._rpm_cmd = 0.0

    def _load_startup_mission(self, mission: EventMission | None, waypoints: Sequence[MissionItem]) -> None:
        """An event file or waypoint items given at start-up: loaded, mode AUTO."""
        if mission is not None:
            self.mission.load_events(mission)
            self.mode = MODE_AUTO
        elif waypoints:
            ok, reason = self.set_mission(waypoints)
            if not ok:
                raise ValueError(reason)
            self.mode = MODE_AUTO

    # ------------------------------------------------------------ configuration

    def _mark_dirty(self) -> None:
        self._configs_dirty = True

    def _refresh_configs(self) -> None:
        if self._configs_dirty:
            self._ctl_config = ControllerConfig.from_params(self.params)
            self._est_config = EstimatorConfig.from_params(self.params, self._origin_param)
            self._nav_config = NavConfig.from_params(self.params)
            rate_hz = getattr(self._ctl_config, "step_rate_hz", None) or self.params.get("CTRL_RATE_HZ")
            self._control_period_us = round(1e6 / rate_hz)
            self._max_rpm = self.params.get("MAX_RPM")
            self._depth_loss_s = self.params.get("DEPTH_LOSS_S")
            self._configs_dirty = False

    def _say(self, text: str, severity: int = SEVERITY_INFO) -> None:
        """An event: stderr line and a STATUSTEXT for the GCS (increasing seq)."""
        self.log(text)
        self._texts.append(StatusText(self._text_seq, severity, text))
        self._text_seq += 1

    # ------------------------------------------------------------ the HIL link

    @property
    def started(self) -> bool:
        """True once the first sensor frame has arrived."""
        return self._hil.started

    @property
    def bad_datagrams(self) -> int:
        return self._hil.bad_datagrams

    @property
    def stale_datagrams(self) -> int:
        return self._hil.stale_datagrams

    @property
    def depth_abort(self) -> bool:
        """The mission was aborted for a lost depth sensor (cleared when pressure is back)."""
        return self._sensors.depth_abort

    def idle_heartbeat(self, signing_timestamp: int = 0) -> bytes:
        """A HEARTBEAT datagram for the wall-clock beat before the first frame (signed no earlier
        than `signing_timestamp`)."""
        return self._hil.idle_heartbeat(signing_timestamp)

    def sign_hil(self, secret_key: bytes, timestamp: int) -> None:
        """Sign the HIL link with the run's key (docs/hil.md "Signing")."""
        self._hil.use_key(secret_key, timestamp)

    def handle_datagram(self, data: bytes) -> bytes | None:
        """The answer datagram to one simulator datagram, or None (nothing to answer)."""
        return self._hil.handle_datagram(data)

    # ------------------------------------------------------------ one step (autopilot.hil.step.Pilot)

    def restart_navigation(self) -> None:
        """The simulator was reset: the estimator starts again."""
        self.estimator.reset()

    def sense(self, step: StepInput, first: bool) -> None:
        """Estimate from this frame's messages; the first frame arms (``auto_arm``); fail-safes."""
        self._refresh_configs()
        assert step.frame is not None
        t_us = step.frame.time_usec
        self._last_frame = step.frame
        if step.gps is not None:
            self._last_gps = step.gps
        self.estimate = self.estimator.update(step.frame, step.gps, step.dvl, step.truth,
                                              step.altimeter, rpm=self._rpm_cmd,
                                              config=self._est_config)
        if first:
            self._on_first_frame(t_us)
        self._watch_sensors(self.estimate, t_us)

    def control_period_us(self) -> int:
        return self._control_period_us

    def control(self, t_us: int, dt_s: float) -> None:
        """One control step: the mode's (or the mission's) command into the controllers."""
        est = self.estimate
        assert est is not None
        self._target_ne = None
        if not self.armed:
            self._neutral()
        elif self.mode == MODE_AUTO:
            self._fly(self._mission_command(t_us, est), dt_s)
        else:
            self._fly(hold_command(self.mode, est, self._hold, self._nav_config,
                                   self.params.get("CRUISE_RPM"), self.depth_abort), dt_s)

    def actuation(self, control_updated: bool) -> tuple[list[float], list[float]]:
        """(HIL controls, AP_STATUS row) of this step: the output while armed, zeros disarmed."""
        assert self.estimate is not None
        c = self._ctl_config
        max_rpm = self._max_rpm
        if self.armed:
            self._rpm_cmd = self._output.rpm
            fins = self._output.fins_rad
        else:
            self._rpm_cmd = 0.0
            fins = (0.0, 0.0, 0.0, 0.0)
        controls = scale_controls(self._rpm_cmd, fins, max_rpm, c.fin_max_deg * DEG)
        status = status_data(StatusInputs(
            mode=self.mode, armed=self.armed, mission_item=self.mission.seq,
            control_updated=control_updated, estimate=self.estimate, output=self._output,
            target_depth_m=self._targets.depth_m, target_heading_rad=self._targets.heading_rad,
            target_rpm=self._targets.rpm, rpm_cmd=self._rpm_cmd, fins_rad=fins,
            target_ne=self._target_ne, mission_state=_AP_STATUS_CODE[self.mission.state],
            mission_time_s=self.mission.time_s(self.estimate.time_usec), max_rpm=max_rpm,
            fin_max_deg=c.fin_max_deg, mission_loads=self.mission.loads))
        return controls, status

    # -- the parts of a step

    def _on_first_frame(self, t_us: int) -> None:
        self._capture_hold()
        if self._auto_arm and self.mission.state is not MissionState.NONE:
            self.armed = True
            self.mode = MODE_AUTO
            self._say(f"armed at t={t_us * 1e-6:.3f} s, mission {self.mission.name}")

    def _watch_sensors(self, e: Estimate, t_us: int) -> None:
        """STATUSTEXT once when a sensor stops (and when it is back); abort on a lost depth."""
        t_s = t_us * 1e-6
        self._sensors.report(e, t_s, self._say)
        limit_s = self._depth_loss_s
        if self._sensors.depth_lost(e, self.armed, limit_s, self._est_config.truth):
            self._abort_to_surface(e, limit_s, t_s)

    def _abort_to_surface(self, e: Estimate, limit_s: float, t_s: float) -> None:
        """The depth-loss fail-safe: mode SURFACE with thrust off (docs/faults.md)."""
        self.mode = MODE_SURFACE
        self._restart_control()
        self._say(f"depth lost for {e.depth_age_s:.1f} s (DEPTH_LOSS_S {limit_s:g} s) at t={t_s:.1f} s: "
                  f"mission aborted, mode SURFACE, thrust off", SEVERITY_CRITICAL)

    def _mission_command(self, t_us: int, est: Estimate) -> MissionCommand:
        if self.mission.start_if_ready(t_us, est, self._nav_config):
            self.controller.reset()
        return self.mission.command(t_us, est, self._nav_config)

    def _fly(self, cmd: MissionCommand, dt_s: float) -> None:
        """Turn a command into the controller output (and targets)."""
        if isinstance(cmd, OpenLoopCommand):
            self._targets = Targets(math.nan, math.nan, cmd.rpm)
            self._output = open_loop_output(cmd.rudder_deg, cmd.elevator_deg, cmd.rpm,
                                            self._ctl_config.fin_max_deg)
        elif cmd.neutral:
            self._neutral()
        else:
            self._closed_loop(cmd, dt_s)
            self._target_ne = cmd.target_ne

    def _closed_loop(self, cmd: NavCommand, dt_s: float) -> None:
        self._targets = Targets(cmd.depth_m, cmd.heading_rad, cmd.rpm)
        self._output = self.controller.step(self._targets, self._measurement(), dt_s,
                                            self._ctl_config)

    def _measurement(self) -> Measurement:
        e = self.estimate
        assert e is not None
        return Measurement(e.depth_m, e.depth_rate_m_s, e.v_body_m_s[2], e.roll_rad, e.pitch_rad,
                           e.yaw_rad, *e.euler_rates_rad_s)

    def _neutral(self, rpm: float = 0.0) -> None:
        c = self._ctl_config
        self._targets = Targets(math.nan, math.nan, rpm)
        self._output = neutral_output(c.trim_rud_deg, c.trim_elev_deg, rpm, c.fin_max_deg)

    def _capture_hold(self) -> None:
        if self.estimate is not None:
            self._hold = Hold.of(self.estimate)

    def fail_safe(self, reason: str) -> None:
        """Disarm: zero thrust, fins neutral (the next answers carry zeros)."""
        if self.armed:
            self._say(f"fail-safe: {reason}: disarmed", SEVERITY_CRITICAL)
        self.armed = False
        self._rpm_cmd = 0.0   # what telemetry reports from now on (no step will come to zero it)
        self._neutral()

    # ------------------------------------------------------------ GCS facade

    def snapshot(self) -> VehicleSnapshot:
        """The current state for telemetry (no side effects)."""
        e = self.estimate
        origin = e.origin if e is not None and e.origin is not None else self._origin_param
        t_us = e.time_usec if e is not None else 0
        frame = self._last_frame
        max_rpm = self.params.get("MAX_RPM")
        sensors, health = self._sensor_bits(e)
        if not self.started:
            status = MAV_STATE_BOOT
        else:
            status = MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY
        return VehicleSnapshot(
            time_s=t_us * 1e-6, time_boot_ms=t_us // 1000, armed=self.armed, custom_mode=self.mode,
            system_status=status,
            pos_ned_m=e.pos_ned_m if e else (0.0, 0.0, 0.0), depth_m=e.depth_m if e else 0.0,
            roll_rad=e.roll_rad if e else 0.0, pitch_rad=e.pitch_rad if e else 0.0,
            yaw_rad=e.yaw_rad if e else 0.0,
            rates_body_rad_s=e.omega_body_rad_s if e else (0.0, 0.0, 0.0),
            vel_ned_m_s=e.v_ned_m_s if e else (0.0, 0.0, 0.0), speed_m_s=e.speed_m_s if e else 0.0,
            lat_deg=e.lat_deg if e else None, lon_deg=e.lon_deg if e else None,
            home_lat_deg=origin[0] if origin else None, home_lon_deg=origin[1] if origin else None,
            pressure_hpa=frame.abs_pressure_hpa if frame else 1013.25,
            water_temperature_c=frame.temperature_c if frame else 15.0,
            rpm=self._rpm_cmd, throttle_pct=100.0 * self._rpm_cmd / max_rpm,
            sensors_present=sensors, sensors_enabled=sensors, sensors_health=health,
            prearm_ok=self.started,
            mission_seq=self._reported_mission_seq(),
            mission_total=self.mission_total, mission_state=self._gcs_mission_state(),
            mission_reached_seq=self.mission.reached_seq, pid=self._pid_terms(),
            status_texts=tuple(self._texts), intended_mode=self._intended_mode,
            gps_fix_type=self._gps_fix_type(e),
            gps_lat_deg=self._last_gps.lat_deg if self._last_gps else None,
            gps_lon_deg=self._last_gps.lon_deg if self._last_gps else None,
            gps_alt_m=self._last_gps.alt_m if self._last_gps else 0.0,
            target_depth_m=self._targets.depth_m, target_heading_rad=self._targets.heading_rad,
            wp_dist_m=(math.hypot(self._target_ne[0] - e.pos_ned_m[0], self._target_ne[1] - e.pos_ned_m[1])
                       if self._target_ne is not None and e is not None else math.nan),
        )

    def _gps_fix_type(self, e: Estimate | None) -> int:
        """GPS_FIX_TYPE now: no GPS before a first message, NO_FIX while none arrives (submerged)."""
        if self._last_gps is None:
            return GPS_FIX_TYPE_NO_GPS
        if e is not None and e.health & SENSOR_GPS:
            return GPS_FIX_TYPE_3D_FIX
        return GPS_FIX_TYPE_NO_FIX

    def _sensor_bits(self, e: Estimate | None) -> tuple[int, int]:
        """(present, healthy) MAV_SYS_STATUS_SENSOR bits; the control bits while armed."""
        sensors = e.present if e else 0
        health = e.health if e else 0
        if self.armed:
            sensors |= _CONTROL_SENSORS
            health |= _CONTROL_SENSORS
        return sensors, health

    def _reported_mission_seq(self) -> int:
        """The current item for MISSION_CURRENT: where a READY mission will start."""
        m = self.mission
        return m.first if m.state is MissionState.READY else max(m.seq, 0)

    def _gcs_mission_state(self) -> int:
        """MISSION_CURRENT.mission_state: a running mission is paused outside armed AUTO."""
        state = self.mission.state
        if state is MissionState.RUNNING:
            return MISSION_STATE_ACTIVE if self.mode == MODE_AUTO and self.armed else MISSION_STATE_PAUSED
        return _MAVLINK_MISSION_STATE[state]

    def _pid_terms(self) -> tuple[PidTerms, ...]:
        out, tg, e = self._output, self._targets, self.estimate
        if e is None:
            return ()
        deg = 1.0 / DEG
        return (
            PidTerms(PID_AXIS_POS_DOWN, "DEP", tg.depth_m, e.depth_m, out.depth.pid.p, out.depth.pid.i,
                     out.depth.pid.d),
            PidTerms(PID_AXIS_YAW, "HDG", tg.heading_rad * deg, e.yaw_rad * deg, out.heading.pid.p,
                     out.heading.pid.i, out.heading.pid.d),
            PidTerms(PID_AXIS_ROLL, "ROL", 0.0, e.roll_rad * deg, out.roll.pid.p, out.roll.pid.i,
                     out.roll.pid.d),
        )

    @property
    def mission_total(self) -> int:
        """Number of items (waypoint mission) or rows (event mission)."""
        return self.mission.total

    @property
    def mission_state(self) -> MissionState:
        return self.mission.state

    def arm(self, armed: bool, force: bool = False) -> tuple[bool, str]:
        """Arm or disarm; arming needs a sensor frame first unless forced."""
        if not armed:
            was = self.armed
            self.armed = False
            self._neutral()
            if was:
                self._say("disarmed")
            return True, "disarmed" if was else "already disarmed"
        if self.armed:
            return True, "already armed"
        if not self.started and not force:
            return False, "cannot arm: no sensor data from the simulator yet"
        self.armed = True
        self._restart_control()
        self._say("armed")
        return True, "armed"

    def _restart_control(self) -> None:
        """Controllers from zero, holding the depth and heading of now."""
        self.controller.reset()
        self._capture_hold()

    def set_mode(self, custom_mode: int) -> tuple[bool, str]:
        """Switch flight mode (ArduSub custom_mode numbers). AUTO resumes a paused mission, restarts
        a complete one, and needs a mission."""
        if custom_mode not in MODE_NAMES:
            return False, f"unsupported mode {custom_mode} (supported: " + ", ".join(
                f"{n} {name}" for n, name in MODE_NAMES.items()) + ")"
        if custom_mode == MODE_AUTO and self.mission.state is MissionState.NONE:
            return False, "cannot enter AUTO: no mission loaded"
        self._intended_mode = custom_mode
        if custom_mode != self.mode:
            self.mode = custom_mode
            self._restart_control()
            if custom_mode == MODE_AUTO:
                self.mission.resume(self.estimate)
            self._say(f"mode {MODE_NAMES[custom_mode]}")
        return True, f"mode {MODE_NAMES[custom_mode]}"

    def set_mission(self, items: Sequence[MissionItem]) -> tuple[bool, str]:
        """Replace the mission with validated waypoint items (empty = clear). It starts (from item 0)
        at the next control step if the vehicle is armed in AUTO."""
        e = self.estimate
        origin = e.origin if e is not None and e.origin is not None else self._origin_param
        try:
            checked = validate_mission(items)
            check_mission_range(checked, origin)
        except MissionItemError as exc:
            return False, str(exc)
        self.mission.load_items(checked)
        if not checked and self.mode == MODE_AUTO:
            self.mode = MODE_MANUAL
        return True, f"{len(checked)} mission items loaded"

    def mission_items(self) -> Sequence[MissionItem]:
        """The waypoint mission (an event mission has no MAVLink items)."""
        return self.mission.items

    def start_mission(self, first: int = 0, last: int = -1) -> tuple[bool, str]:
        """(Re)start the mission at item ``first`` through ``last`` (−1 = the end) and enter AUTO."""
        if self.mission_total == 0:
            return False, "no mission loaded"
        if self.mission.items:
            checked = self.mission.items_range(first, last)
            if isinstance(checked, str):
                return False, checked
            if self.estimate is None or (self.estimate.origin is None and self._origin_param is None):
                return False, "no position origin yet (need a GPS fix or --origin)"
            first, last = checked
        else:
            first, last = 0, self.mission_total - 1
        self.mission.restart(first, last)
        self._intended_mode = MODE_AUTO
        if self.mode != MODE_AUTO:
            self.mode = MODE_AUTO
            self.controller.reset()
            self._say("mode AUTO")
        return True, "mission started"

    def set_current_item(self, seq: int) -> tuple[bool, str]:
        """Continue a waypoint mission at item ``seq`` (or start there next time)."""
        if not self.mission.items:
            return False, "no waypoint mission loaded"
        if not 0 <= seq < len(self.mission.items):
            return False, f"no item {seq} (0..{len(self.mission.items) - 1})"
        self.mission.go_to(seq, self.estimate)
        self._say(f"current mission item {seq}")
        return True, f"current item {seq}"


# ---------------------------------------------------------------- the process loop


class GcsService(Protocol):
    """What :func:`run` needs of a ground-control link (``autopilot.gcs.GcsLink``): a deadline that
    only its own ``poll`` moves, at most ``autopilot.gcs.link.EVENT_INTERVAL_S`` ahead (so input
    waits no longer for its turn), −inf while it has work pending."""

    def next_deadline_s(self) -> float: ...

    def poll(self, now_wall_s: float) -> None: ...


class _Stop(Exception):
    pass


GCS_WAIT_S = 0.005   # wall s: the longest a due GCS link waits while no HIL datagram comes


def run(vehicle: Vehicle, link: HilSocket, pollers: Sequence[Callable[[], None]] = (),
        startup_timeout_s: float = 0.0, recv_timeout_s: float = 0.05,
        monotonic: Callable[[], float] = time.monotonic,
        stop: threading.Event | None = None, gcs: Sequence[GcsService] = (), speed: float = 1.0,
        parent: ParentWatch | None = None) -> int:
    """Serve the HIL link until the link is lost (exit 3: no datagram for ``LINK_TIMEOUT_S``
    simulated seconds, i.e. LINK_TIMEOUT_S / ``speed`` wall seconds), no simulator appears within
    ``startup_timeout_s`` (> 0; exit 4), the launcher is gone (``parent``; exit 5), SIGTERM or
    ``stop`` set (0), SIGINT (130); every end but the first frame's absence disarms first.

    Each turn is one receive on the HIL socket (a blocking one: no busy polling,
    docs/performance.md) and the answer to its datagram; then each GCS link whose deadline has
    come is polled (it reads its own sockets then). A link's deadline is at most 20 ms ahead
    (``EVENT_INTERVAL_S``) and immediate while it has work pending, so HIL frames come first and
    GCS answers still come within tens of ms whatever the simulation speed; while no datagram
    comes, the wait ends after ``GCS_WAIT_S`` for a due link. ``pollers`` are plain callables run
    after every turn. A GCS fault is logged and never stops the loop."""
    def on_term(_signum, _frame):
        raise _Stop()

    main_thread = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, on_term) if main_thread else None
    server = _Server(vehicle, link, gcs, recv_timeout_s, monotonic, speed, parent or ParentWatch(None))
    try:
        return server.serve(startup_timeout_s, stop, pollers)
    except KeyboardInterrupt:
        vehicle.fail_safe("interrupted")
        return EXIT_SIGINT
    except _Stop:
        vehicle.fail_safe("terminated")
        return EXIT_OK
    finally:
        server.close()
        if main_thread:
            signal.signal(signal.SIGTERM, old_term)


class _Server:
    """The socket loop of :func:`run`: the HIL receive, the answer, the GCS deadlines."""

    def __init__(self, vehicle: Vehicle, link: HilSocket, gcs: Sequence[GcsService], recv_timeout_s: float,
                 monotonic: Callable[[], float], speed: float, parent: ParentWatch) -> None:
        self._vehicle = vehicle
        self._link = link
        self._gcs = tuple(gcs)
        self._recv_timeout_s = recv_timeout_s
        self._wait_s = min(recv_timeout_s, GCS_WAIT_S) if self._gcs else recv_timeout_s
        self._now = monotonic
        self._gcs_due_s = [g.next_deadline_s() for g in self._gcs]
        self._next_gcs_s = min(self._gcs_due_s, default=math.inf)
        self._speed = speed
        self._parent = parent
        self._link_timeout_s = vehicle.params.get("LINK_TIMEOUT_S")
        vehicle.params.subscribe(self._on_param)

    def _on_param(self, name: str, value: float) -> None:
        if name == "LINK_TIMEOUT_S":
            self._link_timeout_s = value

    def _link_lost(self, silent_wall_s: float) -> bool:
        """No datagram for LINK_TIMEOUT_S simulated seconds (at the run's speed)."""
        return silent_wall_s * self._speed > self._link_timeout_s

    def serve(self, startup_timeout_s: float, stop: threading.Event | None,
              pollers: Sequence[Callable[[], None]]) -> int:
        vehicle, link = self._vehicle, self._link
        start = last_rx = self._now()
        last_hb = -math.inf
        next_parent_check = start
        while stop is None or not stop.is_set():
            if not vehicle.started:
                now = self._now()
                if now - last_hb >= 1.0:
                    link.send(vehicle.idle_heartbeat(signing_timestamp(time.time())))
                    last_hb = now
                if startup_timeout_s > 0.0 and now - start > startup_timeout_s:
                    vehicle.log(f"no simulator frames within {startup_timeout_s:g} s; exiting")
                    return EXIT_NO_SIMULATOR
            data = self._receive()
            now = self._now()
            if data is not None:
                last_rx = now
                reply = vehicle.handle_datagram(data)
                if reply is not None:
                    link.send(reply)
            elif vehicle.started and self._link_lost(now - last_rx):
                vehicle.log(f"simulator link lost (no datagram for {self._link_timeout_s:g} s"
                            + (f" of simulated time at ×{self._speed:g})" if self._speed != 1.0 else ")"))
                vehicle.fail_safe("simulator link lost")
                return EXIT_LINK_LOST
            if now >= next_parent_check:
                next_parent_check = now + PARENT_CHECK_S
                if self._parent.gone():
                    vehicle.log(f"the launcher (pid {self._parent.parent_pid}) is gone")
                    vehicle.fail_safe("launcher gone")
                    return EXIT_LAUNCHER_LOST
            if now >= self._next_gcs_s:
                self._poll_gcs(now)
            for poll in pollers:
                _guarded(vehicle, poll)
        vehicle.fail_safe("stopped")
        return EXIT_OK

    def _receive(self) -> bytes | None:
        """One HIL datagram: waiting up to the receive timeout (``GCS_WAIT_S`` with a GCS link),
        not at all when a GCS link is due already."""
        if self._next_gcs_s <= self._now():
            return self._link.recv_nowait()
        return self._link.recv(self._wait_s)

    def _poll_gcs(self, now: float) -> None:
        for i, g in enumerate(self._gcs):
            if now >= self._gcs_due_s[i]:
                _guarded(self._vehicle, lambda: g.poll(now))
                self._gcs_due_s[i] = g.next_deadline_s()
        self._next_gcs_s = min(self._gcs_due_s)

    def close(self) -> None:
        """The last GCS turn (the fail-safe's STATUSTEXT and disarmed HEARTBEAT reach the GCS before
        exit)."""
        for g in self._gcs:
            _guarded(self._vehicle, lambda: g.poll(max(self._now(), g.next_deadline_s())))


def _guarded(vehicle: Vehicle, call: Callable[[], None]) -> None:
    try:
        call()
    except (KeyboardInterrupt, _Stop):
        raise
    except Exception as exc:  # a GCS fault must not stop the HIL loop
        vehicle.log(f"GCS poll error: {type(exc).__name__}: {exc}")
