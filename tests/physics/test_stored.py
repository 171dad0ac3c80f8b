"""The scipy-derived vehicle numbers stored on disk (`sitl.plant.stored`): the same bits as
computing them, a new entry when anything they depend on changes, and no scipy submodule
imported by a run that finds them."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sitl.plant import stored as st
from sitl.plant.equilibrium import _waterline_m, floating_depth_m
from sitl.plant.params import _pchip_fin_tables, load_vehicle, resampled_fin_tables

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("vehicle", ["etv", "remus100"])
def test_the_stored_numbers_are_the_computed_ones_bit_for_bit(vehicle):
    p = load_vehicle(vehicle)
    for _ in range(2):   # the first call may compute and store, the second reads
        cl, cd = resampled_fin_tables(p.fin_aero)
        want_cl, want_cd = _pchip_fin_tables(p.fin_aero)
        assert cl.dtype == np.float64 and cl.tobytes() == want_cl.tobytes() and cd.tobytes() == want_cd.tobytes()
        depth = floating_depth_m(p)
        assert depth is not None
        assert np.float64(depth).tobytes() == np.float64(_waterline_m(p.weight_n / p.buoyancy_n,
                                                                     p.hull_radius_m)).tobytes()


def test_a_stored_value_is_read_back_and_computed_once(tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return np.array([0.1, -0.0, np.pi, 1e-300])

    a = st.stored("probe", (np.arange(3.0), 2.5, "x"), compute, code=(st.__file__,), directories=[tmp_path])
    b = st.stored("probe", (np.arange(3.0), 2.5, "x"), compute, code=(st.__file__,), directories=[tmp_path])
    assert len(calls) == 1 and a.tobytes() == b.tobytes() and len(list(tmp_path.iterdir())) == 1


def test_any_input_code_file_or_name_change_is_a_new_key(tmp_path):
    code = tmp_path / "code.py"
    code.write_text("x = 1\n")
    base = st.content_key("n", (np.array([1.0, 2.0]), 3.0), (code,))
    assert st.content_key("n", (np.array([1.0, 2.0]), 3.0), (code,)) == base
    others = [st.content_key("m", (np.array([1.0, 2.0]), 3.0), (code,)),
              st.content_key("n", (np.array([1.0, 2.000000000000001]), 3.0), (code,)),
              st.content_key("n", (np.array([[1.0, 2.0]]), 3.0), (code,)),       # shape
              st.content_key("n", (np.array([1, 2]), 3.0), (code,)),            # dtype
              st.content_key("n", (np.array([1.0, 2.0]), 3.0000000000000004), (code,))]
    code.write_text("x = 2\n")
    others.append(st.content_key("n", (np.array([1.0, 2.0]), 3.0), (code,)))
    assert len({base, *others}) == len(others) + 1


def test_an_unreadable_entry_is_computed_again_and_an_unwritable_place_skipped(tmp_path):
    blocked = tmp_path / "file"
    blocked.write_text("")           # a directory that cannot be created (a file is in the way)
    good = tmp_path / "cache"
    value = st.stored("probe", (1.0,), lambda: np.array([4.0]), code=(), directories=[blocked / "d", good])
    assert value.tolist() == [4.0] and len(list(good.iterdir())) == 1
    entry, = good.iterdir()
    entry.write_bytes(entry.read_bytes()[:20])          # half a file (as a crash could leave)
    assert st.stored("probe", (1.0,), lambda: np.array([5.0]), code=(), directories=[good]).tolist() == [5.0]


_PROBE = """
import json, sys
from sitl.plant.equilibrium import floating_depth_m
from sitl.plant.packing import vehicle_arrays
from sitl.plant.params import load_vehicle
p = load_vehicle("etv")
vehicle_arrays(p), floating_depth_m(p)
print(json.dumps(sorted(m for m in sys.modules if m.startswith(("scipy.optimize", "scipy.interpolate")))))
"""


def test_a_process_that_finds_them_stored_imports_no_scipy_submodule():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    runs = [subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True, env=env)
            for _ in range(2)]   # the first may store them
    assert json.loads(runs[1].stdout.strip().splitlines()[-1]) == []
