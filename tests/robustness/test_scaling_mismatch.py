"""An autopilot started by hand with the wrong --max-rpm / --fin-max-deg: the simulator says so
once (AP_STATUS slots 53-54 against the vehicle file) and keeps flying."""

from __future__ import annotations

import pytest

from .conftest import ap_argv, free_udp_port, result_meta, sim_argv, topic_data

pytestmark = [pytest.mark.udp, pytest.mark.slow]


@pytest.mark.parametrize("ap_flags, expected", [
    ([], []),
    (["--max-rpm", "1500"], ["MAX_RPM 1500 but the vehicle's max_rpm is 2200", "×1.47", "--max-rpm 2200"]),
    (["--fin-max-deg", "20"], ["FIN_MAX_DEG 20 but the vehicle's fins deflect at most 15 deg", "×0.75"]),
])
def test_the_simulator_names_a_scaling_mismatch_once(procs, tmp_path, ap_flags, expected):
    port = free_udp_port()
    log = tmp_path / "scaling.mcap"
    sim = procs.start("sim", sim_argv(port, log, duration_s=5.0))
    ap = procs.start("autopilot", ap_argv(port, extra=ap_flags))
    assert sim.wait(60.0) == 0, sim.err[-5:]
    ap.stop()
    assert result_meta(log)["status"] == "duration_reached"
    lines = [line for line in sim.err if "the autopilot scales" in line]
    if not expected:
        assert lines == []
    else:
        assert len(lines) == 1 and all(e in lines[0] for e in expected), lines
    status = topic_data(log, "/autopilot/status")
    assert len(status) > 40
    want_rpm = float(ap_flags[1]) if ap_flags[:1] == ["--max-rpm"] else 2200.0
    assert status[-1]["max_rpm"] == pytest.approx(want_rpm)
    events = [d["message"] for d in topic_data(log, "/log")]
    assert sum("the autopilot scales" in e for e in events) == len(lines)
