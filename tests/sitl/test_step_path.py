"""The simulator step's compiled parts and its socket wait (issue 11 item 5): the same numbers as
the Python they replaced, and the transport's one-call receive in both of its modes."""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest

from sitl.harness.bench_lockstep import LoopTransport
from sitl.plant import dynamics
from sitl.plant import state as st
from sitl.plant.environment import CurrentProfile, Environment
from sitl.plant.model import saturating_round
from sitl.plant.sensors import SensorParams
from sitl.sim.hil.transport import UdpTransport
from sitl.sim.runner import NullLog, RunConfig, SitlRunner


def reference_clamp_int(v: float, lo: int, hi: int) -> int:
    """The per-field rounding the codec used before (commit 88fdc97, sitl/sim/hil/codec.py)."""
    if lo <= v <= hi:
        return int(round(v))
    if v != v:
        return 0
    return int(min(hi, max(lo, round(v)))) if math.isfinite(v) else (hi if v > 0 else lo)


FIELDS = [(-32768, 32767), (0, 65534), (-(2**31), 2**31 - 1), (0, 35999)]


def test_saturating_round_is_the_per_field_rounding(rng: np.random.Generator) -> None:
    special = [0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 0.49999999999999994, 32766.5, 32767.5, -32768.5, 65534.5,
               2**31 - 1.5, 2**31 - 0.5, -(2**31) - 0.5, 1e300, -1e300, math.inf, -math.inf, math.nan, -0.0, 0.0]
    values = np.concatenate([special, rng.normal(0, 1e5, 5000), rng.normal(0, 1e10, 5000),
                             np.round(rng.normal(0, 1e4, 5000)) + 0.5])
    for lo, hi in FIELDS:
        got = saturating_round(values, np.full(len(values), float(lo)), np.full(len(values), float(hi))).tolist()
        assert got == [reference_clamp_int(float(v), lo, hi) for v in values]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261218)


@pytest.mark.parametrize("current", [False, True])
def test_the_sensor_path_is_derivatives_then_specific_force_bit_for_bit(etv, rng, current: bool) -> None:
    env = Environment(current=CurrentProfile.uniform((0.3, -0.2, 0.05))) if current else Environment()
    for _ in range(50):
        x = st.make_state(pos_ned_m=tuple(rng.normal(size=3) * 10), v_body_m_s=tuple(rng.normal(size=3)))
        q = rng.normal(size=4)
        x[st.QUAT] = q / np.linalg.norm(q)
        x[st.OMEGA] = rng.normal(size=3) * 0.2
        u = np.concatenate([[rng.uniform(-1500, 1500)], rng.uniform(-0.2, 0.2, 4)])
        x_dot, f_body = dynamics.sensor_path(x, u, etv, env)
        want_x_dot = dynamics.derivatives(0.0, x, u, etv, env)
        assert x_dot.tobytes() == want_x_dot.tobytes()
        assert f_body.tobytes() == dynamics.specific_force_body(x, want_x_dot, env).tobytes()


def test_transport_polls_and_waits_in_one_receive() -> None:
    with UdpTransport("127.0.0.1", 0) as transport:
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        try:
            assert transport.recv(0.0) is None            # nothing pending: a poll returns at once
            assert transport.recv(0.002) is None          # nothing within the timeout
            peer.sendto(b"one", transport.address)
            peer.sendto(b"two", transport.address)
            got = transport.recv(5.0)
            assert got is not None and got.data == b"one" and got.source == peer.getsockname()
            polled = None
            for _ in range(1000):                          # the second datagram, by polling
                polled = transport.recv(0.0)
                if polled is not None:
                    break
            assert polled is not None and polled.data == b"two"
            assert transport.recv(0.003) is None and transport.recv(0.002) is None   # a new timeout each
        finally:
            peer.close()


def test_has_datagram_tells_a_waiting_datagram_without_taking_it() -> None:
    transport = UdpTransport("127.0.0.1", 0)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert not transport.has_datagram()
        peer.sendto(b"one", transport.address)
        deadline = time.monotonic() + 5.0
        while not transport.has_datagram():                 # loopback delivery: poll with a deadline
            assert time.monotonic() < deadline, "the datagram never showed as waiting"
        assert transport.has_datagram()                     # still there: asking does not take it
        got = transport.recv(5.0)
        assert got is not None and got.data == b"one"
        assert not transport.has_datagram()
    finally:
        peer.close()
        transport.close()
    assert not transport.has_datagram()                     # a closed transport has nothing waiting


def test_the_log_is_written_while_the_simulator_waits_for_its_answer(etv, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The runner hands the log its waits: `write_until` with the transport's `has_datagram`,
    before every receive, and the steps' records reach the file during the run."""
    from sitl.log.writer import RunLog

    calls: list[int] = []

    class Log(RunLog):
        def write_until(self, busy):  # type: ignore[no-untyped-def]
            calls.append(sum(self.message_counts.values()))
            return super().write_until(busy)

    now = [0.0]

    def clock() -> float:                  # 0.05 s a call: a block handed over every few steps
        now[0] += 0.05
        return now[0]

    transport = LoopTransport()
    asked = [0]

    def has_datagram() -> bool:            # every other question: "not there yet", so records get written
        asked[0] += 1
        return asked[0] % 2 == 0

    transport.has_datagram = has_datagram  # type: ignore[method-assign]
    log = Log(tmp_path / "w.mcap", metadata={"sitl.run": {"t": "1"}}, now_fn=clock)
    runner = SitlRunner(etv, Environment(), SensorParams(), RunConfig(dt_s=0.1, duration_s=20.0),
                        transport, log)  # type: ignore[arg-type]
    result = runner.run()
    assert result.steps == 200
    assert len(calls) >= 200 and calls[-1] > calls[len(calls) // 2] > 0   # written as the run went


def test_the_log_is_written_in_a_wait_no_longer_than_the_wait(etv, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A wait with no datagram writes records until its time is up, then receives for what is
    left: a real-time step is not made late by its log."""
    from sitl.log.tools.bench import _step_inputs
    from sitl.log.writer import RunLog

    now = [0.0]

    def clock() -> float:                  # 1 ms a reading
        now[0] += 0.001
        return now[0]

    log = RunLog(tmp_path / "d.mcap", metadata={"sitl.run": {"t": "1"}}, now_fn=clock)
    for k, (t, tx, _rx, x, small, euler, vel, *_rest) in enumerate(_step_inputs(300, 5)):
        log.log_mavlink(t, "tx", "hil", tx)
        log.log_state(k, t, x, small, euler, 1.0, 47.6, -122.3, vel)   # blocks handed over, records waiting
    transport = LoopTransport()
    transport._pending.clear()             # nothing to receive
    timeouts: list[float] = []
    transport.recv = lambda timeout_s: timeouts.append(timeout_s)  # type: ignore[method-assign,assignment,return-value]
    runner = SitlRunner(etv, Environment(), SensorParams(), RunConfig(dt_s=0.1, duration_s=1.0),
                        transport, log, now_fn=clock)  # type: ignore[arg-type]
    before = sum(log.message_counts.values())
    runner._receive(0.010)
    written = sum(log.message_counts.values()) - before
    assert 0 < written < 20                # about one record a reading of the clock, for 10 ms
    assert timeouts and timeouts[0] <= 0.0  # the wait was used up writing: the receive only polls
    log.sync()
    assert sum(log.message_counts.values()) > before + 100
    log.close({})


def test_without_a_log_no_step_record_is_built(etv, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_args: object) -> None:
        raise AssertionError("a step record was built for a run without a log")

    monkeypatch.setattr(SitlRunner, "_log_step", refuse)
    config = RunConfig(dt_s=0.1, duration_s=3.0)
    runner = SitlRunner(etv, Environment(), SensorParams(), config, LoopTransport(), NullLog(),  # type: ignore[arg-type]
                        x0=st.make_state(pos_ned_m=(0, 0, 10.0)))
    result = runner.run()
    assert result.steps == 30 and result.status.ok
