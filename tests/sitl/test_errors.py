"""User mistakes are one line and exit 2; anything else is a bug: its traceback, exit 1."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import autopilot.cli
from autopilot.errors import AutopilotError
from sitl import cli
from sitl.errors import SitlError

ROOT = Path(__file__).resolve().parents[2]
GOOD_CSV = "# duration_s = 10\nt,rpm,heading_deg,depth_m\n0,880,45,8\n"


def _error_classes(package: str):
    """(file, class name, base names) of every class named *Error (or *Error_) in the package."""
    for path in sorted((ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and node.name.rstrip("_").endswith("Error"):
                yield path.relative_to(ROOT), node.name, [ast.unparse(b).split(".")[-1] for b in node.bases]


@pytest.mark.parametrize("package, base, at_least", [("sitl", "SitlError", 6), ("autopilot", "AutopilotError", 4),
                                                    ("auvlink", "ContractError", 3)])
def test_every_error_class_derives_from_its_packages_base(package, base, at_least):
    found = list(_error_classes(package))
    assert len(found) >= at_least
    # the first base is the package's base or one of the package's own error classes
    own = {name for _, name, _ in found}
    assert [f"{p}: {name}({', '.join(bases)})" for p, name, bases in found
            if name != base and (not bases or bases[0] not in own)] == []


def test_a_user_error_is_one_line_and_exit_2(tmp_path, capsys):
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("")
    event_file = tmp_path / "ev.csv"
    event_file.write_text("t,rpm,rudder_deg,elevator_deg\n0,800,0,0\n")
    rc = cli.main(["openloop", str(event_file), "--duration", "1", "--out", str(not_a_dir / "x.csv")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"auv-sitl openloop: error: {not_a_dir}: cannot create the output directory: ")


def test_a_bad_numba_level_in_the_environment_is_one_line_before_anything_starts(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_OPT", "fast")
    started = []
    monkeypatch.setattr(cli, "build_parser", lambda *a: started.append(a))   # nothing is imported or started
    assert cli.main(["run", "quick_dive_turn"]) == 2
    assert started == []
    assert capsys.readouterr().err.strip() == (
        "auv-sitl run: error: environment NUMBA_OPT='fast': numba takes 0, 1, 2, 3, max "
        "(unset: auv-sitl compiles its kernels at 1)")
    for level in cli.NUMBA_OPT_LEVELS:
        monkeypatch.setenv("NUMBA_OPT", level)
        cli.check_environment()


@pytest.mark.parametrize("level", [*cli.NUMBA_OPT_LEVELS, "fast"])
def test_the_accepted_numba_levels_are_numbas_own(level):
    """numba parses NUMBA_OPT when it is imported and warns (here: fails) for a value it does not take."""
    import os

    done = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-c", "import numba"],
                          env={**os.environ, "NUMBA_OPT": level}, capture_output=True, text=True)
    assert (done.returncode == 0) == (level in cli.NUMBA_OPT_LEVELS), done.stderr[-500:]


def test_a_bug_propagates_from_main(tmp_path, monkeypatch):
    mission = tmp_path / "m.csv"
    mission.write_text(GOOD_CSV)

    def broken(*args, **kwargs):
        raise ValueError("a bug, not the user's mistake")

    monkeypatch.setattr("sitl.plant.params.load_vehicle", broken)
    with pytest.raises(ValueError, match="a bug"):
        cli.main(["run", str(mission), "--no-progress"])
    monkeypatch.setattr(autopilot.cli, "load_event_file", broken)
    with pytest.raises(ValueError, match="a bug"):
        autopilot.cli.main(["--mission", str(mission)])


@pytest.mark.parametrize("module, target, argv", [
    ("sitl.cli", "sitl.plant.params.load_vehicle", ["run", "{mission}", "--no-progress"]),
    ("autopilot.cli", "autopilot.cli.load_event_file", ["--mission", "{mission}"]),
])
def test_a_bug_on_the_command_line_shows_its_traceback_and_exits_1(tmp_path, module, target, argv):
    mission = tmp_path / "m.csv"
    mission.write_text(GOOD_CSV)
    owner, name = target.rsplit(".", 1)
    code = (f"import sys, importlib\n"
            f"def broken(*a, **k): raise RuntimeError('boom')\n"
            f"setattr(importlib.import_module({owner!r}), {name!r}, broken)\n"
            f"from {module} import main\n"
            f"sys.exit(main({[a.format(mission=mission) for a in argv]!r}))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert p.returncode == 1, p.stderr
    assert "Traceback (most recent call last)" in p.stderr and p.stderr.rstrip().endswith("RuntimeError: boom")


def test_the_autopilot_prints_its_user_errors_as_one_line(tmp_path, capsys):
    assert autopilot.cli.main(["--mission", str(tmp_path / "nope.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("autopilot: error: ") and "nope.csv" in err


def test_the_bases_are_distinct_and_user_errors_name_their_input():
    from sitl.errors import PathError, user_path

    assert not issubclass(SitlError, AutopilotError) and not issubclass(AutopilotError, SitlError)
    with pytest.raises(PathError, match=r"^/no/such/dir/x: cannot read it: No such file or directory$"):
        with user_path("/no/such/dir/x", "read it"):
            open("/no/such/dir/x")
    with pytest.raises(KeyError):   # only OSError is the user's
        with user_path("x", "read it"):
            raise KeyError("x")
