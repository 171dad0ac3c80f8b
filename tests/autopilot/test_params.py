"""ParameterStore: order, validation, float32 storage, subscription."""

import math
import re

import numpy as np
import pytest

from autopilot.params import (
    DEFAULT_SPECS, ParamError, ParamSpec, ParameterStore, parse_assignment,
)

REQUIRED = ("DEPTH_KP DEPTH_KI DEPTH_KD HDG_KP HDG_KI HDG_KD ROLL_KP ROLL_KI ROLL_KD DEPTH_DB_M "
            "HDG_DB_DEG ROLL_ON_DEG CTRL_RATE_HZ FIN_MAX_DEG FIN_LIM_DEG MAX_RPM TRIM_ELEV_DEG "
            "TRIM_RUD_DEG CRUISE_RPM WP_RADIUS_M LOS_LOOKAHEAD_M EST_TRUTH LINK_TIMEOUT_S").split()


def test_default_table_has_required_names_and_paper_values():
    store = ParameterStore(DEFAULT_SPECS)
    for name in REQUIRED:
        assert name in store.names
    for name in store.names:
        assert re.fullmatch(r"[A-Z][A-Z0-9_]*", name) and len(name) <= 16
    # paper Table 3 and §4.3
    expect = {"DEPTH_KP": 0.6, "DEPTH_KI": 0.005, "DEPTH_KD": 0.4, "HDG_KP": 0.3, "HDG_KI": 0.01,
              "HDG_KD": 0.2, "ROLL_KP": 0.25, "ROLL_KI": 0.0, "DEPTH_DB_M": 2.0,
              "HDG_DB_DEG": 2.0, "ROLL_ON_DEG": 1.0, "CTRL_RATE_HZ": 1.0}
    for name, value in expect.items():
        assert store.get(name) == pytest.approx(value, rel=1e-6)
    # documented deviations (docs/autopilot.md, "Flying the ETV model"); each has a paper value
    deviations = {"ROLL_KD": 0.1, "ROLL_RATE_HZ": 10.0, "PITCH_RATE_HZ": 10.0, "PITCH_KP": 0.5,
                  "PITCH_KD": 1.0, "PITCH_LIM_DEG": 20.0, "FIN_LIM_DEG": 5.0, "AHRS_ACC_COMP": 1.0}
    for name, value in deviations.items():
        assert store.get(name) == pytest.approx(value, rel=1e-6)
    paper = ParameterStore(DEFAULT_SPECS, {"ROLL_KD": 1.0, "ROLL_RATE_HZ": 1.0, "PITCH_RATE_HZ": 1.0,
                                           "PITCH_KP": 0.0, "PITCH_KD": 0.0, "AHRS_ACC_COMP": 0.0})
    assert paper.get("ROLL_RATE_HZ") == 1.0


def test_index_order_and_len():
    store = ParameterStore(DEFAULT_SPECS)
    assert len(store) == len(DEFAULT_SPECS)
    for i, spec in enumerate(DEFAULT_SPECS):
        assert store.index(spec.name) == i
    assert list(store.as_dict()) == list(store.names)


def test_set_rounds_to_float32_and_notifies():
    store = ParameterStore(DEFAULT_SPECS)
    seen = []
    store.subscribe(lambda n, v: seen.append((n, v)))
    stored = store.set("DEPTH_KP", 0.1)
    assert stored == float(np.float32(0.1)) and stored != 0.1
    assert store.get("DEPTH_KP") == stored
    assert seen == [("DEPTH_KP", stored)]


@pytest.mark.parametrize("name,value,fragment", [
    ("NOPE", 1.0, "unknown parameter 'NOPE'"),
    ("DEPTH_KP", math.nan, "not finite"),
    ("DEPTH_KP", math.inf, "not finite"),
    ("DEPTH_KP", -1.0, "outside [0, 100]"),
    ("EST_TRUTH", 2.0, "outside [0, 1]"),
    ("DEPTH_KP", "abc", "not a number"),
])
def test_rejected_values_one_line(name, value, fragment):
    store = ParameterStore(DEFAULT_SPECS)
    seen = []
    store.subscribe(lambda n, v: seen.append(n))
    before = store.as_dict()
    with pytest.raises(ParamError) as info:
        store.set(name, value)
    msg = str(info.value)
    assert fragment in msg and "\n" not in msg
    assert store.as_dict() == before and seen == []


def test_overrides_validated():
    store = ParameterStore(DEFAULT_SPECS, {"MAX_RPM": 1200})
    assert store.get("MAX_RPM") == 1200.0
    with pytest.raises(ParamError, match="CTRL_RATE_HZ"):
        ParameterStore(DEFAULT_SPECS, {"CTRL_RATE_HZ": 0.0})


def test_spec_validation():
    with pytest.raises(ParamError):
        ParamSpec("lower_case", 0, 0, 1, "", "")
    with pytest.raises(ParamError):
        ParamSpec("A_NAME_LONGER_THAN_16", 0, 0, 1, "", "")
    with pytest.raises(ParamError):
        ParamSpec("X", 2, 0, 1, "", "")
    with pytest.raises(ParamError, match="duplicate"):
        ParameterStore([ParamSpec("X", 0, 0, 1, "", ""), ParamSpec("X", 0, 0, 1, "", "")])


def test_parse_assignment():
    assert parse_assignment("DEPTH_KP=0.7") == ("DEPTH_KP", 0.7)
    with pytest.raises(ParamError, match="NAME=VALUE"):
        parse_assignment("DEPTH_KP")
    with pytest.raises(ParamError, match="not a number"):
        parse_assignment("DEPTH_KP=x")
