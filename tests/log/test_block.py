"""The step block (sitl.log.block): queued calls written later give the messages, bytes and order
of the per-record path, written when made or in the caller's waits (`RunLog.write_until`)."""

from __future__ import annotations

import io
import math
from collections.abc import Callable

import numpy as np
import pytest
from mcap.reader import make_reader

from sitl.log import block
from sitl.log.tools.bench import _step_inputs
from sitl.log.writer import RunLog


def _scenario(buf: io.BytesIO, now_fn: Callable[[], float] | None = None, steps: int = 160,
              wait: Callable[[RunLog], None] = lambda log: None) -> None:
    """Every topic, with each unusual case once: events between records, steps without controls
    or status, non-finite state / forces / actuators (dropped with an ERROR), eight controls, an
    unknown sensor field, a status missing a field, with an extra one, with a None. `wait(log)`
    runs before each step, where the simulator waits for the autopilot."""
    log = RunLog(buf, metadata={"sitl.run": {"t": "1"}}, now_fn=now_fn, flush_every_steps=20)
    for k, (t, tx, rx, x, small, euler, vel, forces, controls, u, sensors, status) in enumerate(_step_inputs(steps, 5)):
        wait(log)
        if k % 37 == 5:
            log.log_event(t, "warning", f"event at {k}")
        log.log_mavlink(t, "tx", "hil", tx)
        if k > 3:
            log.log_mavlink(t, "rx", "hil", rx)
        if k == 100:
            x = x.copy()
            x[2] = math.nan
        log.log_state(k, t, x, small, euler, 1.0, 47.6, -122.3, vel)
        if k == 101:
            forces = {**forces, "fins": np.full(6, np.inf)}
        log.log_forces(k, t, forces)
        if k == 102:
            u = u.copy()
            u[1] = math.nan
        log.log_actuators(k, t, None if k < 4 else controls[:8] if k == 103 else controls, 129 if k > 10 else 0, 1,
                          u, u)
        log.log_sensors(k, t, {**sensors, "bogus": 1} if k == 104 else sensors)
        if k > 3:
            fields = dict(status)
            first = next(iter(fields))
            if k == 105:
                fields.pop(first)
            if k == 106:
                fields["extra_field"] = 1.0
            if k == 107:
                fields[first] = None
            log.log_autopilot_status(k, t, fields)
    log.close({"status": "test"})


def _messages(buf: io.BytesIO) -> list[tuple[str, int, bytes]]:
    return [(c.topic, m.log_time, m.data)
            for _, c, m in make_reader(io.BytesIO(buf.getvalue())).iter_messages(log_time_order=False)]


def test_block_encoding_gives_the_bytes_of_the_per_record_path(monkeypatch: pytest.MonkeyPatch) -> None:
    blocked, per_record = io.BytesIO(), io.BytesIO()
    _scenario(blocked)
    for name in ("states", "forces", "actuators", "statuses"):     # every row through the per-record path
        monkeypatch.setattr(block, name, lambda *a: [None] * len(a[-1]))
    _scenario(per_record)
    assert blocked.getvalue() == per_record.getvalue()
    topics = [t for t, _, _ in _messages(blocked)]
    assert topics.count("/log") == 5 + 3 + 2   # the events, the non-finite records, the two unknown fields
    assert topics.count("/sim/state") == 159 and topics.count("/sim/actuators") == 159


class _Busy:
    """A `busy` for `write_until` that lets `records` records through per wait (then says busy)."""

    def __init__(self, records: int) -> None:
        self.records, self.asked, self.left = records, 0, records

    def wait(self, log: RunLog) -> None:
        self.left = self.records
        log.write_until(self)

    def __call__(self) -> bool:
        self.asked += 1
        self.left -= 1
        return self.left < 0


def _clock() -> Callable[[], float]:
    now = [0.0]

    def clock() -> float:               # 0.05 s a call: blocks of a few steps, chunks closed now and then
        now[0] += 0.05
        return now[0]
    return clock


@pytest.mark.parametrize("records_per_wait", [0, 3, 40])
def test_blocks_written_in_the_callers_waits_give_the_messages_in_order(records_per_wait: int) -> None:
    on_caller, in_waits = io.BytesIO(), io.BytesIO()
    _scenario(on_caller)
    busy = _Busy(records_per_wait)
    _scenario(in_waits, now_fn=_clock(), wait=busy.wait)
    expected = _messages(on_caller)
    assert _messages(in_waits) == expected and len(expected) > 1000
    assert busy.asked > 0


def test_write_until_writes_nothing_when_busy_and_stops_when_busy() -> None:
    def steps(log: RunLog) -> None:
        for k, (t, tx, rx, x, small, euler, vel, *_rest) in enumerate(_step_inputs(30, 5)):
            log.log_mavlink(t, "tx", "hil", tx)
            log.log_state(k, t, x, small, euler, 1.0, 47.6, -122.3, vel)

    direct = RunLog(io.BytesIO(), metadata={"sitl.run": {"t": "1"}})
    steps(direct)
    direct.sync()
    log = RunLog(io.BytesIO(), metadata={"sitl.run": {"t": "1"}}, now_fn=_clock(), flush_every_steps=20)
    steps(log)                          # with the clock's 0.05 s a call: blocks handed over, some written
    written = sum(log.message_counts.values())
    assert written < sum(direct.message_counts.values())       # steps are waiting in the backlog
    assert log.write_until(lambda: True) is False
    assert sum(log.message_counts.values()) == written          # busy from the start: nothing written
    assert log.write_until(_Busy(5)) is True
    after_five = sum(log.message_counts.values())
    assert written < after_five <= written + 5 * 2              # five records (a /sim/state brings its /tf)
    log.write_until(lambda: False)
    assert log.write_until(lambda: False) is False              # nothing left to write
    log.sync()
    assert log.message_counts == direct.message_counts and log.message_counts["/sim/state"] == 30
    log.close({})
    direct.close({})


def test_arrays_are_copied_when_logged(tmp_path) -> None:  # type: ignore[no-untyped-def]
    buf = io.BytesIO()
    log = RunLog(buf, metadata={"sitl.run": {"t": "1"}}, now_fn=lambda: 0.0)
    x, u = np.zeros(13), np.zeros(5)
    x[3] = 1.0
    log.log_state(0, 0.0, x, np.zeros(6), np.zeros(3), 0.0, 1.0, 2.0, np.zeros(3))
    log.log_actuators(0, 0.0, None, 0, 0, u, u)
    x[0], u[0] = 5.0, 7.0                       # the caller reuses its arrays before the block is written
    log.close({})
    from sitl.log.reader import read_messages

    path = tmp_path / "c.mcap"
    path.write_bytes(buf.getvalue())
    msgs, _ = read_messages(path, ["/sim/state", "/sim/actuators"])
    state, act = (m.data for m in msgs)
    assert state["pos_ned_m"]["x"] == 0.0 and act["applied"]["rpm"] == 0.0


def test_an_error_in_a_handed_over_block_is_raised_by_the_call_that_writes_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from sitl.log import reader as R

    path = tmp_path / "e.mcap"
    log = RunLog(path, metadata={"sitl.run": {"t": "1"}}, now_fn=lambda: 0.0)
    log.log_state(0, 0.0, np.zeros(12), np.zeros(6), np.zeros(3), 0.0, 1.0, 2.0, np.zeros(3))   # 12, not 13
    with pytest.raises(ValueError):
        log.close({})
    assert log.closed and R.is_finished(path)
