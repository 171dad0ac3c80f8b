"""GcsLink: the autopilot's ground-control MAVLink link (QGroundControl, MAVProxy, MAVSDK, scripts).

Non-blocking: the autopilot calls `poll(now_wall_s)` often (between sensor frames, and at least
every ~10 ms of wall time); each call handles a bounded share of the pending datagrams (fair
across sources: `autopilot.gcs.transport`), sends due telemetry and returns. Stream intervals are on wall time (see telemetry.py), so answers and telemetry reach the
GCS within tens of milliseconds at any simulation speed. `now_wall_s` is any monotonic wall clock
in seconds chosen by the caller (tests drive it explicitly); it is used only for pacing and
timeouts, never for estimation or control.
"""

from __future__ import annotations

import logging
from typing import Any, Iterable

from autopilot.gcs.codec import (
    COMPONENT_ID, SYSTEM_ID, FrameParser, GcsPolicy, Out, Requester, load_dialect, make_mav, statustext_msgs,
)
from autopilot.gcs.commands import CommandServer
from autopilot.gcs.ftp import handle_ftp
from autopilot.gcs.interface import VehicleInterface, VehicleSnapshot
from autopilot.gcs.mission_protocol import MissionServer
from autopilot.gcs.params_protocol import ParamServer
from autopilot.gcs.telemetry import StreamScheduler, build_many, current_mode, default_intervals_for, heartbeat
from auvlink import signing
from auvlink.endpoints import Endpoint, parse_endpoint
from auvlink.ids import DEFAULT_GCS_ENDPOINTS
from autopilot.gcs.transport import PeerKey, UdpTransport

log = logging.getLogger(__name__)

EVENT_INTERVAL_S = 0.02        # how often snapshots are checked for events (texts, items reached, mode)
BAD_DATA_WARN_INTERVAL_S = 5.0
PEER_EXPIRE_CHECK_S = 1.0

_PARAM_TYPES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})
_MISSION_TYPES = frozenset({"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                            "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL",
                            "MISSION_SET_CURRENT", "MISSION_ACK"})
_COMMAND_TYPES = frozenset({"COMMAND_LONG", "COMMAND_INT", "SET_MODE"})


class GcsLink:
    """MAVLink 2 server for ground-control clients on several UDP endpoints."""

    def __init__(self, vehicle: VehicleInterface, endpoints: Iterable[str | Endpoint] = DEFAULT_GCS_ENDPOINTS, *,
                 mav_dialect: str = "ardupilotmega", peer_timeout_s: float = 10.0,
                 system_id: int = SYSTEM_ID, component_id: int = COMPONENT_ID,
                 policy: GcsPolicy = GcsPolicy(), signing_timestamp: int = 0) -> None:
        eps = [e if isinstance(e, Endpoint) else parse_endpoint(e, flag="GCS endpoint") for e in endpoints]
        if not eps:
            raise ValueError("GcsLink needs at least one endpoint")
        self._vehicle = vehicle
        self._m = load_dialect(mav_dialect)
        self._mav = make_mav(self._m, system_id, component_id)
        self._policy = policy
        if policy.secret_key is not None:   # every message from the vehicle signed (docs/ground_control.md)
            signing.enable(self._mav, policy.secret_key, timestamp=signing_timestamp)
        self._ids = (system_id, component_id)
        self._transport = UdpTransport(eps, peer_timeout_s)
        self._parsers = [FrameParser(self._m, policy.secret_key) for _ in self._transport.sockets]
        self.refused: dict[str, int] = {"unsigned": 0, "sysid": 0}   # messages the policy dropped
        self._streams = StreamScheduler(default_intervals_for(self._m))
        self._params = ParamServer(vehicle.params, self._m)
        self._missions = MissionServer(vehicle, self._m)
        self._commands = CommandServer(vehicle, self._m, self._streams, self._missions, vehicle.snapshot)
        self._next_event_s = float("-inf")
        self._next_expire_s = 0.0
        self._last_text_seq: int | None = None
        self._last_hb_key: tuple[bool, int, int] | None = None
        self._bad_reported = 0
        self._shed_reported = 0
        self._refused_reported = 0
        self._next_bad_warn_s = 0.0
        self._handler_errors = 0

    # -- public ------------------------------------------------------------------------------
    @property
    def sockets(self) -> list[Any]:
        """Sockets to select() on: the link has input when one is readable."""
        return self._transport.sockets

    def local_address(self, sock_index: int = 0) -> tuple[str, int]:
        return self._transport.local_address(sock_index)

    def next_deadline_s(self) -> float:
        """Wall time by which `poll` should be called again (at most EVENT_INTERVAL_S ahead: its
        input waits no longer); −inf while work is pending (a parameter list, a backlog, a flood)."""
        t = min(self._streams.next_due_s(), self._next_event_s + EVENT_INTERVAL_S)
        if self._params.busy or self._transport.backlog or self._transport.unread:
            t = float("-inf")
        return t

    def send_statustext(self, severity: int, text: str) -> None:
        """Send an event text to every peer now (MAV_SEVERITY)."""
        self._send([Out(t) for t in statustext_msgs(self._m, severity, text)])

    def close(self) -> None:
        self._transport.close()

    def __enter__(self) -> "GcsLink":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def poll(self, now_wall_s: float) -> None:
        """Handle all pending input and send whatever is due. Never blocks, never raises on bad input."""
        out: list[Out] = []
        for peer, data in self._transport.receive(now_wall_s):
            for msg in self._parsers[peer[0]].parse(data):
                out += self._dispatch(msg, peer, now_wall_s)
        self._report_bad_data(now_wall_s)
        out += self._params.poll(now_wall_s)
        out += self._missions.poll(now_wall_s)
        due = self._streams.due(now_wall_s) if self._streams.next_due_s() <= now_wall_s else []
        if due or now_wall_s >= self._next_event_s + EVENT_INTERVAL_S:
            snap = self._vehicle.snapshot()
            out += self._events(snap, due)
            out += [Out(m) for m in build_many(self._m, due, snap)]
            self._next_event_s = now_wall_s
        if now_wall_s >= self._next_expire_s:
            self._next_expire_s = now_wall_s + PEER_EXPIRE_CHECK_S
            before = set(self._transport.peers())
            self._transport.expire(now_wall_s)
            for gone in before - set(self._transport.peers()):
                self._params.forget(gone)
                self._missions.forget(gone)
        self._send(out)

    # -- internals ---------------------------------------------------------------------------
    def _send(self, out: list[Out]) -> None:
        for o in out:
            data = o.msg.pack(self._mav)
            self._mav.seq = (self._mav.seq + 1) % 256
            self._transport.send(data, o.peer)

    def _dispatch(self, msg: Any, peer: PeerKey, now_wall_s: float) -> list[Out]:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src == self._ids:
            return []                                   # our own traffic looped back
        refusal = self._policy.refusal(msg)
        if refusal:
            self.refused[refusal] += 1                 # reported with the malformed frames
            return []
        self._transport.touch(peer, now_wall_s)
        target_system = getattr(msg, "target_system", None)
        target_component = getattr(msg, "target_component", None)
        if target_system not in (None, 0, self._ids[0]) or target_component not in (None, 0, self._ids[1]):
            return []                                   # for another vehicle or component
        who = Requester(peer, src[0], src[1])
        kind = msg.get_type()
        try:
            if kind in _COMMAND_TYPES:
                return self._commands.handle(msg, who, now_wall_s)
            if kind in _PARAM_TYPES:
                return self._params.handle(msg, who, now_wall_s)
            if kind in _MISSION_TYPES:
                return self._missions.handle(msg, who, now_wall_s)
            if kind == "FILE_TRANSFER_PROTOCOL":
                return handle_ftp(self._m, msg, who)
            if kind == "PING" and msg.target_system == 0:
                return [Out(self._m.MAVLink_ping_message(msg.time_usec, msg.seq, src[0], src[1]), peer)]
        except Exception:  # a bug in one handler must not stop the vehicle's link
            self._handler_errors += 1
            if self._handler_errors <= 3 or self._handler_errors % 100 == 0:
                log.warning("GCS link: error handling %s from %d/%d (%d so far)", kind, src[0], src[1],
                            self._handler_errors, exc_info=self._handler_errors <= 3)
        return []

    def _events(self, snap: VehicleSnapshot, due: list[int]) -> list[Out]:
        out: list[Out] = []
        key = (snap.armed, snap.custom_mode, snap.system_status)
        if key != self._last_hb_key and self._last_hb_key is not None and 0 not in due:
            out.append(Out(heartbeat(self._m, snap)))   # mode/arm changes show at once
            if self._last_hb_key[1] != snap.custom_mode:
                out.append(Out(current_mode(snap)))      # standard modes: emitted on any mode change
        self._last_hb_key = key
        for t in snap.status_texts:
            if self._last_text_seq is None or t.seq > self._last_text_seq:
                out += [Out(m) for m in statustext_msgs(self._m, t.severity, t.text, t.seq)]
                self._last_text_seq = t.seq
        out += self._missions.on_snapshot(snap)
        return out

    def _report_bad_data(self, now_wall_s: float) -> None:
        bad = sum(p.bad_frames for p in self._parsers)
        shed = self._transport.shed
        refused = sum(self.refused.values())
        if ((bad > self._bad_reported or shed > self._shed_reported or refused > self._refused_reported)
                and now_wall_s >= self._next_bad_warn_s):
            if bad > self._bad_reported:
                log.warning("GCS link: ignored %d malformed MAVLink frame(s) (%d in total)", bad - self._bad_reported, bad)
            if shed > self._shed_reported:
                log.warning("GCS link: dropped %d datagram(s) beyond their sources' rate (%d in total: a flood?)",
                            shed - self._shed_reported, shed)
            if refused > self._refused_reported:
                log.warning("GCS link: refused %d message(s) (in total %d unsigned or badly signed, %d from "
                            "system ids not allowed)", refused - self._refused_reported, self.refused["unsigned"],
                            self.refused["sysid"])
            self._bad_reported, self._shed_reported, self._refused_reported = bad, shed, refused
            self._next_bad_warn_s = now_wall_s + BAD_DATA_WARN_INTERVAL_S

    @property
    def bad_frames(self) -> int:
        return sum(p.bad_frames for p in self._parsers)

    @property
    def shed(self) -> int:
        """Datagrams dropped unread by the per-poll bounds (a flood's excess)."""
        return self._transport.shed
