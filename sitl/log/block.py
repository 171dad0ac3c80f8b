"""The step block: `RunLog`'s calls queued as they come, encoded many steps at once (docs/logging.md).

A `log_*` call on the simulator's thread only appends its arguments (numpy arrays copied) to the
queue, `(Kind, args)` in call order. When the block is due, `RunLog` encodes each fixed-width
topic's rows in one go (`wire.FixedLayout.encode_rows`: the bytes `encode` gives each row) with
the functions here, then writes every queued call in its order, so the file holds the messages of
the per-call writer in the same order. A function returns one entry per row: the bytes (and, for
the state, the row's floats the viz topics need), or None where the row goes through the
per-record path (a non-finite value and its ERROR line, an unusual shape or type).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import IntEnum
from operator import attrgetter, itemgetter
from typing import Any, Protocol

import numpy as np

from sitl.log import schemas as S
from sitl.log import wire

ARMED_FLAG = 128   # MAV_MODE_FLAG_SAFETY_ARMED
N_CONTROLS = 16    # HIL_ACTUATOR_CONTROLS.controls


class ToLog(Protocol):
    """A record that gives its log mapping when asked (`SensorFrame`)."""

    def to_log(self) -> Mapping[str, Any]: ...


class Kind(IntEnum):
    """What a queued call logs."""

    MAVLINK = 0
    STATE = 1
    FORCES = 2
    ACTUATORS = 3
    SENSORS = 4
    STATUS = 5
    EVENT = 6


def own(value: Any) -> Any:
    """A numpy array copied (the caller may reuse it before the block is written); else as given."""
    return value.copy() if type(value) is np.ndarray else value


def _matrix(values: Sequence[Any], width: int) -> np.ndarray | None:
    """Rows of `width` floats as an (n, width) array, or None when a row has another shape."""
    try:
        out = np.array(values, dtype=float)
    except (TypeError, ValueError):
        return None
    n = len(values)
    if out.shape == (n, width) or (width == 1 and out.shape == (n,)):
        return out.reshape(n, width)
    return None


def states(layout: wire.FixedLayout, rows: Sequence[tuple[Any, ...]]) -> list[tuple[bytes, list[float]] | None]:
    """`/sim/state` of `log_state` argument tuples (step, t_s, x, accel_body, euler_rad, depth_m,
    lat_deg, lon_deg, vel_ned): per row its bytes and its floats [t_s, x (13), euler (3), vel_ned
    (3), accel_body (6), depth, lat, lon] (29)."""
    step, t, x, accel, euler, depth, lat, lon, vel = zip(*rows)
    parts = [_matrix(t, 1), _matrix(x, 13), _matrix(euler, 3), _matrix(vel, 3), _matrix(accel, 6),
             _matrix(depth, 1), _matrix(lat, 1), _matrix(lon, 1)]
    if any(p is None for p in parts):
        return [None] * len(rows)
    values = np.hstack(parts)   # type: ignore[arg-type]
    data = layout.encode_rows([np.array(step), *values.T])
    finite = np.isfinite(values).all(axis=1)
    return [(d, v) if ok else None for d, v, ok in zip(data, values.tolist(), finite.tolist())]


def forces(layout: wire.FixedLayout, rows: Sequence[tuple[Any, ...]]) -> list[bytes | None]:
    """`/sim/forces` of `log_forces` argument tuples (step, t_s, forces: ForceGroups or mapping)."""
    step, t, groups = zip(*rows)
    get = itemgetter(*S.FORCE_GROUPS) if isinstance(groups[0], Mapping) else attrgetter(*S.FORCE_GROUPS)
    try:
        wrenches = _matrix([np.concatenate(get(g)) for g in groups], 6 * len(S.FORCE_GROUPS))
    except (AttributeError, KeyError, TypeError, ValueError):
        wrenches = None
    times = _matrix(t, 1)
    if wrenches is None or times is None:
        return [None] * len(rows)
    data = layout.encode_rows([np.array(step), times[:, 0], *wrenches.T])
    return _where(data, np.isfinite(wrenches).all(axis=1))


def actuators(with_controls: wire.FixedLayout, without: wire.FixedLayout,
              rows: Sequence[tuple[Any, ...]]) -> list[bytes | None]:
    """`/sim/actuators` of `log_actuators` argument tuples (step, t_s, controls, mode, flags,
    commanded, applied): rows without controls or with `N_CONTROLS` of them at once."""
    out: list[bytes | None] = [None] * len(rows)
    for layout, picked in ((without, [i for i, r in enumerate(rows) if r[2] is None]),
                           (with_controls, [i for i, r in enumerate(rows)
                                            if r[2] is not None and len(r[2]) == N_CONTROLS])):
        if not picked:
            continue
        step, t, controls, mode, flags, commanded, applied = zip(*(rows[i] for i in picked))
        times, act = _matrix(t, 1), _matrix([(*c, *a) for c, a in zip(commanded, applied)], 10)
        ctl = None if layout is without else _matrix(controls, N_CONTROLS)
        if times is None or act is None or (layout is with_controls and ctl is None):
            continue
        try:
            modes, flag_values = np.array(mode, dtype=np.int64), np.array(flags, dtype=np.int64)
        except (TypeError, ValueError, OverflowError):
            continue
        head = [np.array(step), times[:, 0], np.full(len(picked), layout is with_controls)]
        data = layout.encode_rows([*head, *([] if ctl is None else ctl.T), modes, flag_values,
                                   (modes & ARMED_FLAG) != 0, *act.T])
        for i, d in zip(picked, _where(data, np.isfinite(act).all(axis=1))):
            out[i] = d
    return out


def statuses(layout: wire.FixedLayout, names: tuple[str, ...], rows: Sequence[tuple[Any, ...]]) -> list[bytes | None]:
    """`/autopilot/status` of `log_autopilot_status` argument tuples (step, t_s, fields) whose
    fields are exactly `names` in order (the usual case); None for the others."""
    picked = [i for i, r in enumerate(rows) if tuple(r[2]) == names]
    out: list[bytes | None] = [None] * len(rows)
    if not picked:
        return out
    step, t, fields = zip(*(rows[i] for i in picked))
    values = _matrix([list(f.values()) for f in fields], len(names))   # None -> NaN, as the per-record path
    times = _matrix(t, 1)
    if values is None or times is None:
        return out
    for i, d in zip(picked, layout.encode_rows([np.array(step), times[:, 0], *values.T])):
        out[i] = d
    return out


def _where(data: list[bytes], keep: np.ndarray) -> list[bytes | None]:
    return [d if ok else None for d, ok in zip(data, keep.tolist())]
