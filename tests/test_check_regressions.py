"""The benchmark guard's comparison: a ratio more than 25% worse than its committed value fails."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def guard():
    spec = importlib.util.spec_from_file_location("check_regressions", ROOT / "benchmarks" / "check_regressions.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["check_regressions"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_a_slowed_kernel_is_a_regression_either_way_round(guard):
    """A lower-is-better ratio (meshfix / baseline seconds) that grew by more than 25%, and a
    higher-is-better one (baseline / meshfix) that shrank by more than that factor, each give one line."""
    F = guard.Figure
    figs = [F("t lower", 0.05, 0.05 * 1.3, False), F("s higher", 20.0, 20.0 / 1.3, True)]
    lines = guard.regressions(figs)
    assert len(lines) == 2
    assert lines[0].startswith("REGRESSION t lower") and lines[1].startswith("REGRESSION s higher")


def test_within_tolerance_and_improvements_pass(guard):
    """Ratios within 25% of the committed value, or better than it, are no regression."""
    F = guard.Figure
    figs = [F("a", 0.05, 0.05 * 1.2, False), F("b", 0.05, 0.01, False), F("c", 20.0, 20.0 / 1.2, True),
            F("d", 20.0, 90.0, True)]
    assert guard.regressions(figs) == []
    assert guard.regressions([F("a", 0.05, 0.05 * 1.2, False)], tolerance=0.1) != []


def test_a_broken_figure_is_a_regression(guard):
    """A fresh ratio that is NaN or zero (a failed run) cannot pass."""
    F = guard.Figure
    assert len(guard.regressions([F("nan", 0.05, float("nan"), False), F("zero", 20.0, 0.0, True)])) == 2


def test_a_slowed_function_makes_the_guard_fail(guard, monkeypatch):
    """With a probe whose baseline is fixed and whose meshfix figure is timed on a function slowed by
    ``slow_down``, main() prints one regression line and returns 1; unslowed it returns 0."""
    import time
    import types

    fake = types.ModuleType("fake_kernel")
    fake.kernel = lambda: None
    monkeypatch.setitem(sys.modules, "fake_kernel", fake)

    def probe():
        t = guard._timed(lambda: fake.kernel())
        return [guard.Figure("fake kernel seconds / 0.2 s", 0.1, (t + 0.02) / 0.2, False)]

    monkeypatch.setattr(guard, "PROBES", {"fake": probe})
    monkeypatch.setattr(guard, "FULL", {})
    monkeypatch.setattr("meshfix.pipeline.repair", lambda *a, **k: None)
    assert guard.main(["--only", "fake"]) == 0
    t = time.perf_counter()
    assert guard.main(["--only", "fake", "--slow", "fake_kernel:kernel=0.05"]) == 1
    assert time.perf_counter() - t >= 0.05
