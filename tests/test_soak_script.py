"""The soak script's "Reading it" section from its hourly table (scripts/soak.py)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

_PATH = Path(__file__).resolve().parent.parent / "scripts" / "soak.py"
_spec = importlib.util.spec_from_file_location("soak_script", _PATH)
S = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = S
_spec.loader.exec_module(S)

REPORT = SimpleNamespace(estimator={"depth_err_max_m": 0.011}, passed=True,
                         legs=[SimpleNamespace(depth_err_mean_m=-1.7)] * 10)


def text(rows):
    return "\n".join(S.reading(rows, 1690.0, 24.0, REPORT))


def test_a_flat_cost_reads_as_no_trend_and_memory_growth_is_per_hour_and_per_step():
    rows = [(h, 500.0 + (20.0 if h % 2 else -20.0), 90.0 + 0.5 * h, 40.0) for h in range(24)]
    t = text(rows)
    assert "flat: the trend is within half the hour-to-hour spread" in t and "480–520 µs" in t
    assert "90 → 102 MB (+0.50 MB per simulated hour, +14 B per step)" in t
    assert "70 MB per simulated hour" in t and "Checks all pass; 10 legs" in t and "≤ 11 mm" in t


def test_a_rising_cost_is_flagged():
    rows = [(h, 500.0 + 30.0 * h, 90.0, 40.0) for h in range(24)]
    t = text(rows)
    assert "rising beyond the hour-to-hour spread: look for a leak" in t
    assert "+30.0 µs per step per simulated hour, +690 µs" in t


def test_a_rise_smaller_than_the_spread_is_flat():
    rows = [(h, 500.0 + 1.6 * h + (80.0 if h == 5 else 0.0), 90.0, 40.0) for h in range(24)]
    assert "flat: the trend" in text(rows)
