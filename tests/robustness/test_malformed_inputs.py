"""Malformed mission, plan, vehicle and parameter files and bad flags through `auv-sitl run`:
exit 2, exactly one line naming the file (and line / item / key) or the flag, nothing flown
(the two processes, started before the checks to load their modules, are killed without ever
being given their arguments), no log. The table is
`malformed_cases.CASES`, rendered in docs/robustness.md."""

from __future__ import annotations

import subprocess

import pytest

from auvlink.process import ARGS_ON_STDIN
from sitl import cli

from .conftest import PY, ENV
from .malformed_cases import BEGIN, CASES, DOC, END, GOOD_CSV, render_table, suffix


def matches(line: str, expected: str) -> bool:
    return line.startswith(expected[:-1]) if expected.endswith("…") else line == expected


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_malformed_file_is_one_exact_line_and_nothing_runs(case, tmp_path, capsys, monkeypatch):
    bad = tmp_path / f"{case.name}{suffix(case.kind)}"
    bad.write_text(case.text)
    mission = tmp_path / "good.csv"
    mission.write_text(GOOD_CSV)
    log = tmp_path / "never.mcap"
    started: list[Unstarted] = []
    monkeypatch.setattr(subprocess, "Popen", lambda argv, **kw: Unstarted(argv, started))
    argv = ["run", str(mission if case.kind in ("vehicle", "param") else bad), "--log", str(log), "--no-progress"]
    if case.kind == "vehicle":
        argv += ["--vehicle", str(bad)]
    argv += [f.replace("{file}", str(bad)).replace("{dir}", str(tmp_path)) for f in case.flags]
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2
    expected = case.message.replace("{file}", str(bad)).replace("{dir}", str(tmp_path))
    assert len(lines) == 1 and matches(lines[0], expected), lines
    assert not log.exists() and "Traceback" not in err
    assert all(p.argv[-1] == ARGS_ON_STDIN and p.killed for p in started)   # only ever waiting for arguments


class Unstarted:
    """Stands in for a child process of the launcher: one started to wait for its arguments
    (`auvlink.process.ARGS_ON_STDIN`) may only be killed; giving it arguments (its stdin) fails."""

    def __init__(self, argv: list[str], started: list[Unstarted]) -> None:
        self.argv, self.killed, self.returncode = list(argv), False, None
        started.append(self)

    def kill(self) -> None:
        self.killed, self.returncode = True, -9

    def wait(self, timeout: float | None = None) -> int:
        assert self.killed, "waited for a child that was never stopped"
        return -9


@pytest.mark.udp
def test_the_real_command_line_prints_the_same_line(tmp_path):
    case = next(c for c in CASES if c.name == "toml_unknown_sensor")   # the one that used to start the simulator
    bad = tmp_path / "v.toml"
    bad.write_text(case.text)
    mission = tmp_path / "good.csv"
    mission.write_text(GOOD_CSV)
    p = subprocess.run([PY, "-m", "sitl.cli", "run", str(mission), "--vehicle", str(bad), "--log",
                        str(tmp_path / "never.mcap"), "--no-progress"], capture_output=True, text=True,
                       timeout=60, env=ENV)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and matches(lines[0], case.message.replace("{file}", str(bad)))
    assert not (tmp_path / "never.mcap").exists()


def test_docs_table_is_up_to_date():
    text = DOC.read_text()
    assert BEGIN in text and END in text
    assert f"{BEGIN}\n{render_table()}\n{END}" in text, "run: python -m tests.robustness.malformed_cases"
