"""MAVLink parameter protocol over a ParameterStore: list (paced), read, set, value. All REAL32.

A PARAM_SET is always answered with PARAM_VALUE to every peer: the new value when accepted, the
unchanged value when refused, then a STATUSTEXT with the store's one-line reason; a refusal is
preceded by a PARAM_ERROR (ardupilotmega dialect) to the sender.
"""

from __future__ import annotations

import math
import struct
from types import ModuleType
from typing import Any, Hashable, Sequence

from autopilot.gcs.codec import Out, Requester, statustext_msgs, text_field
from autopilot.gcs.interface import SEVERITY_WARNING, ParameterStoreLike

MAV_PARAM_TYPE_REAL32 = 9
MAV_PARAM_ERROR_DOES_NOT_EXIST = 1
MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE = 2
PARAMS_PER_MS = 1.0       # list pacing: 1000 PARAM_VALUE/s at most
MAX_BURST = 32            # never more than this many in one poll


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def param_names(store: ParameterStoreLike) -> Sequence[str]:
    names = store.names
    return tuple(names() if callable(names) else names)


class ParamServer:
    """Answers PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET for one store."""

    def __init__(self, store: ParameterStoreLike, dialect: ModuleType) -> None:
        self._store = store
        self._m = dialect
        self._queues: dict[Hashable, list[int]] = {}     # peer -> indices still to send
        self._budget = float(MAX_BURST)
        self._last_poll_s: float | None = None

    def value_msg(self, index: int) -> Any:
        names = param_names(self._store)
        name = names[index]
        return self._m.MAVLink_param_value_message(name.encode("ascii")[:16], _f32(self._store.get(name)),
                                                   MAV_PARAM_TYPE_REAL32, len(names), index)

    def handle(self, msg: Any, who: Requester, now_wall_s: float) -> list[Out]:
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            self._queues[who.peer] = list(range(len(param_names(self._store))))
            return self.poll(now_wall_s)
        if kind == "PARAM_REQUEST_READ":
            return self._read(msg, who)
        if kind == "PARAM_SET":
            return self._set(msg, who)
        return []

    def _read(self, msg: Any, who: Requester) -> list[Out]:
        names = param_names(self._store)
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                return self._warn(f"PARAM_REQUEST_READ: no parameter index {msg.param_index} (have {len(names)})", who)
            return [Out(self.value_msg(msg.param_index), who.peer)]
        name = text_field(msg.param_id)
        if name not in names:
            return self._warn(f"PARAM_REQUEST_READ: unknown parameter {name!r}", who)
        return [Out(self.value_msg(names.index(name)), who.peer)]

    def _error(self, who: Requester, name: str, index: int, code: int) -> list[Out]:
        """PARAM_ERROR (MAVSDK reports it at once instead of timing out), when the dialect has it."""
        cls = getattr(self._m, "MAVLink_param_error_message", None)
        if cls is None:
            return []
        return [Out(cls(who.system_id, who.component_id, name.encode("ascii", "replace")[:16], index, code), who.peer)]

    def _set(self, msg: Any, who: Requester) -> list[Out]:
        names = param_names(self._store)
        name = text_field(msg.param_id)
        if name not in names:
            return self._warn(f"PARAM_SET: unknown parameter {name!r}") + self._error(
                who, name, -1, MAV_PARAM_ERROR_DOES_NOT_EXIST)
        index = names.index(name)
        value = float(msg.param_value)
        reason = ""
        if msg.param_type not in (0, MAV_PARAM_TYPE_REAL32):
            reason = f"{name}: param_type {msg.param_type} refused, all parameters are REAL32 (9)"
        elif not math.isfinite(value):
            reason = f"{name}: value {value} is not a finite number"
        else:
            try:
                self._store.set(name, value)
            except ValueError as exc:
                reason = str(exc).splitlines()[0] if str(exc) else f"{name}: value {value:g} refused"
        if not reason:
            return [Out(self.value_msg(index))]
        # PARAM_ERROR first: MAVSDK resends a PARAM_SET echoed with another value, and the late
        # answer to that resend would fail its next request for the same name.
        return (self._error(who, name, index, MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
                + [Out(self.value_msg(index))]
                + [Out(t) for t in statustext_msgs(self._m, SEVERITY_WARNING, f"PARAM_SET {reason}")])

    def _warn(self, text: str, who: Requester | None = None) -> list[Out]:
        return [Out(t, who.peer if who else None) for t in statustext_msgs(self._m, SEVERITY_WARNING, text)]

    def poll(self, now_wall_s: float) -> list[Out]:
        """Paced PARAM_VALUEs of pending lists."""
        if self._last_poll_s is not None:
            self._budget = min(MAX_BURST, self._budget + max(0.0, now_wall_s - self._last_poll_s) * 1e3 * PARAMS_PER_MS)
        self._last_poll_s = now_wall_s
        out: list[Out] = []
        for peer in list(self._queues):
            queue = self._queues[peer]
            while queue and self._budget >= 1.0:
                out.append(Out(self.value_msg(queue.pop(0)), peer))
                self._budget -= 1.0
            if not queue:
                del self._queues[peer]
        return out

    @property
    def busy(self) -> bool:
        return bool(self._queues)

    def forget(self, peer: Hashable) -> None:
        self._queues.pop(peer, None)
