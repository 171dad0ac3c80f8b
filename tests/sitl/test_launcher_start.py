"""`auv-sitl run` starts both processes before its checks (`auvlink.process.command_line`): they
wait for their arguments on stdin, a bad input kills them before they have done anything, and
the autopilot is given its arguments only once the simulator is listening."""

from __future__ import annotations

import io
import subprocess
import sys

import pytest

from auvlink import process
from sitl.errors import UsageError
from sitl.harness import launcher


def test_the_command_line_is_the_arguments_or_a_json_line_on_stdin(monkeypatch):
    calls: list[int] = []
    assert process.command_line(["--vehicle", "etv"], lambda: calls.append(1)) == ["--vehicle", "etv"]
    assert calls == []                                        # no start-up work for an ordinary command line
    monkeypatch.setattr(sys, "stdin", io.StringIO('["--vehicle", "remus100", "--seed", "3"]\n'))
    assert process.command_line([process.ARGS_ON_STDIN], lambda: calls.append(1)) == [
        "--vehicle", "remus100", "--seed", "3"]
    assert calls == [1]
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))        # the launcher closed it: nothing to run
    assert process.command_line([process.ARGS_ON_STDIN], lambda: None) is None


@pytest.mark.parametrize("module", ["sitl", "autopilot"])
def test_a_process_waiting_for_its_arguments_ends_quietly_when_none_come(module):
    p = subprocess.run([sys.executable, "-m", module, process.ARGS_ON_STDIN], input="", capture_output=True,
                       text=True, timeout=120)
    assert (p.returncode, p.stdout, p.stderr) == (0, "", "")


def test_both_processes_start_before_the_checks_and_a_bad_input_kills_them(tmp_path, monkeypatch):
    started: list[subprocess.Popen] = []
    real = launcher.subprocess.Popen

    def spy(argv, **kw):
        started.append(real(argv, **kw))
        return started[-1]

    def refuse(o):
        assert [p.args[2:] for p in started] == [["sitl", process.ARGS_ON_STDIN], ["autopilot", process.ARGS_ON_STDIN]]
        assert all(p.poll() is None for p in started)         # both waiting for their arguments
        raise UsageError("a bad mission")

    monkeypatch.setattr(launcher.subprocess, "Popen", spy)
    monkeypatch.setattr(launcher, "_prepare", refuse)
    with pytest.raises(UsageError, match="a bad mission"):
        launcher.run_mission("tests/missions/short_dive.csv", log=tmp_path / "run.mcap")
    assert len(started) == 2 and all(p.returncode is not None for p in started)   # killed and reaped
    assert not (tmp_path / "run.mcap").exists()


def test_the_autopilot_gets_its_arguments_once_the_simulator_is_listening(tmp_path, monkeypatch):
    order: list[str] = []
    real = launcher._give_arguments

    def spy(proc, command):
        order.append(command[2])
        if command[2] == "autopilot":   # the simulator has printed its banner: its socket is bound
            order.append("sim listening" if proc is not None and _sim_has_bound(tmp_path) else "sim not listening")
        real(proc, command)

    monkeypatch.setattr(launcher, "_give_arguments", spy)
    out = launcher.run_mission("tests/missions/short_dive.csv", log=tmp_path / "run.mcap", duration_s=121.0,
                               gcs=("none",))
    assert out.status in ("duration_reached", "completed"), out.reason
    assert order == ["sitl", "autopilot", "sim listening"]


def _sim_has_bound(tmp_path) -> bool:
    """The simulator opens its log after binding its HIL socket, before its banner."""
    return (tmp_path / "run.mcap").exists()
