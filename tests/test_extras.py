"""The test extra carries no GUI stack: MAVProxy (which declares vtk and opencv) is installed by
.ci/run with --no-deps beside its console's own needs (extra mavproxy-console), so the real
MAVProxy tests still run in CI (README, "Install"); the sample workflow installs auv-sitl from its
git URL and flies a shipped mission by name, the suite's workflow runs .ci/run."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUI_STACK = ("mavproxy", "vtk", "opencv")


def _extras() -> dict[str, list[str]]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["optional-dependencies"]


def test_the_test_extra_has_no_gui_stack() -> None:
    test = [r.lower() for r in _extras()["test"]]
    assert not [r for r in test if r.startswith(GUI_STACK)]
    assert any(r.startswith("mavsdk") for r in test) and any(r.startswith("websockets") for r in test)


def test_ci_installs_mavproxy_without_its_dependencies_and_requires_it() -> None:
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "pip install --quiet -e '.[mavproxy-console]'" in ci
    assert "pip install --quiet --no-deps 'MAVProxy" in ci and "mavproxy.py not installed" in ci
    assert ci.index("--no-deps 'MAVProxy") < ci.index("python -m pytest -q")
    assert "mavproxy-console" in _extras() and any(r.startswith("MAVProxy") for r in _extras()["mavproxy"])


def test_the_sample_workflow_installs_auv_sitl_as_a_user_would_and_flies_a_shipped_mission() -> None:
    yaml = pytest.importorskip("yaml")
    from sitl.harness.missions import resolve_mission

    flow = yaml.safe_load((ROOT / ".github" / "workflows" / "sitl-mission.yml").read_text(encoding="utf-8"))
    (job,) = flow["jobs"].values()
    assert job["env"]["AUV_SITL"].startswith("auv-sitl @ git+")
    runs = [s["run"] for s in job["steps"] if "run" in s]
    assert 'python -m pip install "$AUV_SITL"' in runs
    assert not [r for r in runs if "pip install" in r and ("-e " in r or " ." in r or "[test]" in r)]
    assert any(r.startswith('auv-sitl run "$MISSION"') for r in runs)
    assert resolve_mission(job["env"]["MISSION"]).exists()          # a shipped mission, by name
    # numba's kernels kept between jobs: the cached path is where NUMBA_CACHE_DIR points, restored before the flight
    names = [s.get("uses", s.get("run", "")) for s in job["steps"]]
    (cache,) = [s for s in job["steps"] if s.get("uses", "").startswith("actions/cache@")]
    assert job["env"]["NUMBA_CACHE_DIR"] == "${{ github.workspace }}/" + cache["with"]["path"]
    assert cache["with"]["restore-keys"] and cache["with"]["key"].startswith(cache["with"]["restore-keys"])
    assert names.index(cache["uses"]) < next(i for i, n in enumerate(names) if n.startswith('auv-sitl run "$MISSION"'))
    suite = yaml.safe_load((ROOT / ".github" / "workflows" / "tests.yml").read_text(encoding="utf-8"))
    assert any(s.get("run") == ".ci/run" for s in suite["jobs"]["suite"]["steps"])
