"""The numba baseline of the hierarchical lattice (experiments/baselines_hierarchical.py,
timed by experiments/benchmark_hierarchical.py) computes the same bands and the same
dynamics as jaxshear. Skipped where numba is not installed (it is a benchmark extra)."""

import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "experiments"))
import baselines_hierarchical as baseline


@pytest.fixture(scope="module")
def kernels():
    return baseline.make_numba_kernels()


def test_numba_bands_equal_find_band_ties_included(kernels):
    baseline.check_band(kernels, geometries=((1, 2, 2), (3, 2, 2), (2, 3, 2), (2, 2, 3)))


def test_numba_run_with_jaxshear_draws_equals_simulate_step_by_step(kernels):
    baseline.check_dynamics(kernels, n=3, s=2, b=2, steps=120, seed=5)
    baseline.check_dynamics(kernels, n=2, s=3, b=2, steps=60, seed=6)


def test_a_wrong_draw_is_caught(kernels, monkeypatch):
    """The dynamics check compares every step: one fresh level changed makes it fail."""
    run_levels = kernels["run_levels"]

    def off_by_one(cost, choice, news, n, s, b):
        news = news.copy()
        news[len(news) // 2, 0] += 1
        return run_levels(cost, choice, news, n, s, b)

    monkeypatch.setitem(kernels, "run_levels", off_by_one)
    with pytest.raises(AssertionError, match="differ"):
        baseline.check_dynamics(kernels, n=3, s=2, b=2, steps=40, seed=5)
