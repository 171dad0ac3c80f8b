"""The writer's fast paths (direct MCAP message records, orjson-native payloads) write exactly
the bytes of the general paths."""

import io
import math
import types

import numpy as np

from sitl.log.writer import RunLog


def _write(fast_messages: bool, mapping) -> tuple[bytes, dict[str, int]]:
    buf = io.BytesIO()
    log = RunLog(buf, metadata={"sitl.run": {"test": "1"}}, fast_messages=fast_messages, flush_every_steps=7,
                 chunk_size=4096)
    rng = np.random.default_rng(3)
    for k in range(60):
        t = 0.1 * k
        x = rng.normal(size=13)
        log.log_state(k, t, x, rng.normal(size=6), rng.normal(size=3), 5.0, 47.6, -122.3, rng.normal(size=3))
        log.log_forces(k, t, {g: rng.normal(size=6) for g in
                              ("hydrostatics", "fins", "propeller", "damping", "coriolis", "contact", "total")})
        log.log_actuators(k, t, [0.1, math.nan] + [0.0] * 14, 129, 1, rng.normal(size=5), rng.normal(size=5))
        sensors = {"imu": {"accel_m_s2": [float(v) for v in rng.normal(size=3)], "updated": True},
                   "gps": {"valid": False}, "fields_updated": 7, "noise": {"accel_m_s2": [0.1, 0.2, 0.3]}}
        status = {"depth_m": float(rng.normal()), "target_north_m": math.nan,
                  "speed_m_s": math.inf if k == 20 else 1.5}
        log.log_sensors(k, t, mapping(sensors))
        log.log_autopilot_status(k, t, mapping(status))
        log.log_mavlink(t, "tx", "hil", bytes([0xFD, 1, 0, 0, k % 256, 1, 51, 0, 0, 0, 7, 0, 0]))
    counts = log.message_counts
    log.close({"status": "ok"})
    return buf.getvalue(), counts


def test_fast_message_records_are_byte_identical_to_the_mcap_writer():
    assert _write(True, dict) == _write(False, dict)


def test_fast_payloads_are_byte_identical_to_the_general_path():
    fast = _write(True, dict)
    general = _write(True, types.MappingProxyType)  # not a dict: takes the general path
    assert fast == general
    assert general[1]["/log"] == 1  # one warning: the infinite speed_m_s (NaN is a plain null)
