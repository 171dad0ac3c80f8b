"""`auv-sitl run` end to end: two processes over loopback UDP, lockstep, faster than real time."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from sitl import clock
from sitl.log.tools.info import summarize

MISSIONS = Path(__file__).parent.parent / "missions"
REPO_MISSIONS = Path(__file__).parent.parent.parent / "missions"
pytestmark = [pytest.mark.udp, pytest.mark.slow]


def test_short_mission_passes_its_checks_with_the_estimator_in_the_loop(fly_mission):
    r = fly_mission(MISSIONS / "short_dive.csv")
    assert r.passed, r.summary()
    assert r.status == "completed"
    assert [round(g.depth_m) for g in r.report.legs] == [8, 12]
    for leg in r.report.legs:
        assert leg.settle_time_s is not None and leg.settle_time_s < 120
    # the estimator, fed only by MAVLink sensor messages, tracks the truth
    assert r.report.estimator["depth_err_max_m"] < 0.1
    assert r.report.estimator["heading_err_rms_deg"] < 3.0
    assert r.report.estimator["roll_err_rms_deg"] < 3.0


def test_mission_built_to_fail_exits_non_zero(fly_mission):
    r = fly_mission(MISSIONS / "built_to_fail.csv")
    assert r.exit_code == 1
    failed = {c.key: c.detail for c in r.report.checks if not c.passed}
    assert "leg 0 never settled" in failed["settle_s"]


def test_bad_mission_file_is_a_one_line_error_and_nothing_runs(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,rpm,heading_deg,depth_m\n0,880,north,10\n")
    log = tmp_path / "never.mcap"
    p = subprocess.run([sys.executable, "-m", "sitl.cli", "run", str(bad), "--log", str(log)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{bad}:2" in lines[0] and "heading_deg" in lines[0]
    assert not log.exists()


def _flying_run(tmp_path: Path, name: str) -> tuple[subprocess.Popen, Path, str]:
    """`auv-sitl run` of short_dive.csv, stretched to 1,200 s so that it is still flying when the
    test acts on it however fast the loop is, in a session of its own, once it is flying (its log
    past 50 kB): (the launcher, the log, the marker both children inherit in their environment)."""
    log = tmp_path / f"{name}.mcap"
    marker = f"{os.getpid()}-{tmp_path.name}"      # inherited by both children (their arguments come on stdin)
    p = subprocess.Popen([sys.executable, "-m", "sitl.cli", "run", str(MISSIONS / "short_dive.csv"), "--log", str(log),
                          "--no-progress", "--duration", "1200"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, env={**os.environ, "RUN_MISSIONS_TEST": marker})
    assert len(_with_env("RUN_MISSIONS_TEST", marker)) >= 1     # the probe sees the run's processes
    deadline = clock.Deadline(60.0)
    while not (log.exists() and log.stat().st_size > 50_000):   # wait until it is flying
        assert not deadline.expired(), "the run never started logging"
        assert p.poll() is None, p.communicate()
        clock.sleep(0.05)
    return p, log, marker


def _stopped_cleanly(p: subprocess.Popen, log: Path, marker: str) -> str:
    """The launcher's stdout, once it has exited 130 without a traceback, its log finished with
    more than ten states and no child of the run left."""
    out, err = p.communicate(timeout=30)
    assert p.returncode == 130, (out, err)
    assert "Traceback" not in err
    s = summarize(log)
    assert s.finished                                            # closed properly, not just recoverable
    assert next(t for t in s.topics if t.topic == "/sim/state").count > 10
    assert _with_env("RUN_MISSIONS_TEST", marker) == []          # no stray processes: both children have exited
    return out


def test_ctrl_c_stops_both_processes_and_leaves_a_readable_log(tmp_path):
    p, log, marker = _flying_run(tmp_path, "interrupted")
    os.killpg(p.pid, signal.SIGINT)                              # what a terminal's Ctrl-C does
    assert "interrupted: stopped by Ctrl-C" in _stopped_cleanly(p, log, marker)


def test_sigterm_to_the_launcher_stops_both_processes_reports_and_leaves_a_readable_log(tmp_path):
    """``docker stop``, ``timeout`` or a cancelled CI job: SIGTERM to the launcher alone is handled as
    Ctrl-C (before: the launcher died without a report, its children noticed only later)."""
    p, log, marker = _flying_run(tmp_path, "terminated")
    p.send_signal(signal.SIGTERM)                                # the launcher only
    out = _stopped_cleanly(p, log, marker)
    assert "interrupted: stopped by SIGTERM" in out and "verdict: INTERRUPTED" in out, out


def test_ctrl_c_during_start_up_stops_both_processes_and_names_no_unwritten_log(tmp_path):
    log = tmp_path / "early.mcap"
    marker = f"{os.getpid()}-{tmp_path.name}"
    p = subprocess.Popen([sys.executable, "-m", "sitl.cli", "run", str(MISSIONS / "short_dive.csv"), "--log", str(log),
                          "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, env={**os.environ, "RUN_MISSIONS_TEST": marker})
    deadline = clock.Deadline(60.0)
    while len(_with_env("RUN_MISSIONS_TEST", marker)) < 3:      # the launcher and both children are up
        assert not deadline.expired(), "the children were never started"
        assert p.poll() is None, p.communicate()
        clock.sleep(0.01)
    os.killpg(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 130, (out, err)
    assert "Traceback" not in err
    if log.exists():                                             # the simulator had opened it: closed properly
        assert summarize(log).finished
        assert f"log:     {log}" in out
    elif out:                                                    # a summary: it names no log that is not there
        assert f"log:     none ({log} was not written" in out
    else:                                                        # stopped before the flight: one line
        assert err.strip().splitlines() == ["auv-sitl: interrupted"], err
    # no stray processes: a child that Ctrl-C caught inside its own start (before the launcher
    # held it) ends at its stdin's end, just after the launcher
    deadline = clock.Deadline(10.0)
    while _with_env("RUN_MISSIONS_TEST", marker):
        assert not deadline.expired(), f"still running: {_with_env('RUN_MISSIONS_TEST', marker)}"
        clock.sleep(0.01)


def _with_env(name: str, value: str) -> list[int]:
    """The pids of the live processes whose environment has ``name=value`` (from /proc)."""
    want = f"{name}={value}".encode()
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and want in (entry / "environ").read_bytes().split(b"\0"):
                pids.append(int(entry.name))
        except OSError:     # gone, or not ours to read
            continue
    return pids



def test_remus100_flies_its_mission_with_its_own_gains(fly_mission):
    """REMUS 100 is open-loop stable in both planes (docs/physics.md "Fin lift"); the ETV's gains with
    REMUS's own trim and cruise (sitl/plant/vehicles/remus100.parm) fly it: every leg settles,
    heading and roll stay small, the estimator tracks the truth."""
    r = fly_mission(REPO_MISSIONS / "remus100_dive_turn.csv", vehicle="remus100")
    assert r.passed, r.summary()
    assert [round(g.depth_m) for g in r.report.legs] == [10, 15, 10]
    for leg in r.report.legs:
        assert leg.settle_time_s is not None and leg.settle_time_s < 120
        assert leg.heading_err_rms_deg < 3.0
        assert leg.roll_max_deg < 5.0        # the propeller heels it 0.7° at cruise
    assert r.report.estimator["heading_err_rms_deg"] < 3.0


def test_remus100_with_the_etv_gains_and_no_trim_holds_heading_but_rides_deep(fly_mission):
    # Before the fins had their lifting-line lift (issue 13) REMUS spun on the ETV's gains; now only
    # the missing +2.3° elevator trim shows: it holds heading and flies below its targets.
    r = fly_mission(REPO_MISSIONS / "remus100_dive_turn.csv", vehicle="remus100", vehicle_params=False)
    assert r.status == "completed"
    for leg in r.report.legs:
        assert leg.heading_err_rms_deg < 5.0
        assert leg.depth_err_mean_m > 0.5


def test_the_shipped_plan_is_reported_one_leg_per_mission_item(fly_mission):
    """missions/box_survey.plan: five waypoints, a 60 s loiter, return to launch, surface."""
    r = fly_mission(REPO_MISSIONS / "box_survey.plan")
    assert r.passed, r.summary()
    assert r.status == "completed"
    legs = r.report.legs
    assert [round(g.depth_m) for g in legs] == [10, 10, 15, 15, 10, 10, 10, 0]
    assert [g.heading_judged for g in legs] == [True] * 5 + [False, True, False]   # the loiter; surfacing
    assert legs[5].length_s == pytest.approx(60.0, abs=0.2)
    for g in legs[:5]:                          # line-of-sight legs track their moving heading target
        assert g.settle_time_s is not None and g.heading_err_rms_deg < 5.0
    assert legs[-1].rpm == 300                  # NAV_LAND surfaces at SURF_RPM


def test_remus100_flies_the_plan_and_surfaces_under_power(fly_mission):
    r = fly_mission(REPO_MISSIONS / "box_survey.plan", vehicle="remus100")
    assert r.passed, r.summary()
    legs = r.report.legs
    # stable in pitch, REMUS climbs to the surface at the ETV's SURF_RPM (it needed 0 rpm when it was not)
    assert legs[-1].depth_m == 0.0 and legs[-1].rpm == 300 and not legs[-1].heading_judged
    for g in legs[:5]:
        assert g.settle_time_s is not None and g.heading_err_rms_deg < 5.0
