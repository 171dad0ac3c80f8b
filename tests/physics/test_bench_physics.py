"""`auv-sitl bench --physics-only` prints the physics figures (numbers only, never asserted)."""

import argparse
import re

from sitl.harness import bench


def test_physics_only_bench_prints_its_figures(capsys):
    args = argparse.Namespace(vehicle="etv", dt=0.1, time=0.05, steps=10, physics_only=True, no_warmup=True, against=None)
    assert bench.run(args) == 0
    out = capsys.readouterr().out
    for label in ("RK4 steps/s", "derivative evals/s", "per force group", "peak memory"):
        assert label in out
    steps_per_s = float(re.search(r"RK4 steps/s\s+(\d+)", out).group(1))
    assert steps_per_s > 0
    for group in ("hydrostatics", "fins", "propeller", "damping", "coriolis"):
        assert re.search(rf"{group} \d+\.\d", out)


def test_the_floor_and_the_batch_log_figures_are_numbers(tmp_path):
    import math

    from sitl.harness.bench_lockstep import handoff_us

    wall, beyond = handoff_us(20.0, n=50)
    assert math.isfinite(wall) and beyond == wall - 20.0
    assert math.isfinite(bench.trajectory_log_us(tmp_path / "t.mcap", n=500))


def test_bench_against_a_directory_that_is_not_a_checkout_is_one_line_error(tmp_path, capsys):
    from sitl import cli

    assert cli.main(["bench", "--against", str(tmp_path), "--only", "quick_dive_turn"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"auv-sitl bench: error: --against {tmp_path}: not a checkout of auv-sitl (no sitl/ and missions/)"


def test_trees_compared_get_the_users_numba_level_not_the_one_this_process_defaulted_to(monkeypatch):
    import os

    from sitl.harness import bench_commands
    from sitl.plant import model

    assert os.environ["NUMBA_OPT"] == (model.USER_NUMBA_OPT or "1")   # importing the plant set the default
    monkeypatch.setattr(model, "USER_NUMBA_OPT", None)
    assert "NUMBA_OPT" not in bench_commands._users_environment()
    monkeypatch.setattr(model, "USER_NUMBA_OPT", "2")
    assert bench_commands._users_environment()["NUMBA_OPT"] == "2"
    assert {k: v for k, v in bench_commands._users_environment().items() if k != "NUMBA_OPT"} == \
        {k: v for k, v in os.environ.items() if k != "NUMBA_OPT"}
