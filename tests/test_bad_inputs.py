"""Every scene key that sizes an allocation: a huge value is refused in one line (or the
run is planned) by the scene's validation and the memory plan, before anything compiles,
and the refusal itself allocates almost nothing (traced with tracemalloc, which counts
NumPy's buffers: deterministic, unlike a time limit). The time grid is never listed
before the plan caps it: a grid holds at most every step (steps + 1 points)."""

import tracemalloc

import numpy as np
import pytest

import jaxshear
from jaxshear.dynamics.recording import time_grid
from jaxshear.files.tables import SceneError
from jaxshear.runs import planning

BUDGET = 4 * 2**30  # the plan's memory budget here: the same refusals on every machine
PEAK = 32 * 2**20  # what validating and planning may allocate, at most

many = ", ".join(str(i) for i in range(0, 10**7, 100))  # 100,000 increasing steps
CASES = {
    "sizes": ("sizes = [1000000000]\nsteps = 10", r"^a lattice of 1e\+18 cells"),
    "sizes (tilted)": (
        'lattice = "tilted"\nsizes = [1000000000]\nsteps = 10',
        r"^a lattice of 5e\+17 cells",
    ),
    "sizes (bond)": (
        'disorder = "bond"\nsizes = [100000000]\nsteps = 10',
        r"^a lattice of 3e\+16 cells",
    ),
    "sizes (hierarchical)": (
        'lattice = "hierarchical"\ndisorder = "bond"\nsizes = [1099511627776]\nsteps = 10',
        r"^a lattice of 1\.21e\+24 cells",
    ),
    "branches": (
        'lattice = "hierarchical"\ndisorder = "bond"\nbranches = 1000000000\nsizes = [4]\n'
        "steps = 10",
        r"^a lattice of 4e\+18 cells",
    ),
    "segments": (
        'lattice = "hierarchical"\ndisorder = "bond"\nsegments = 1000000000\n'
        "sizes = [1000000000]\nsteps = 10",
        r"^size 1000000000 needs about .* per sample",
    ),
    "samples": (
        "sizes = [16]\nsamples = 1000000000000000\nsteps = 10",
        r"^size 16 needs about .* of host memory \(1000000000000000 samples",
    ),
    "steps": ("sizes = [16]\nsteps = 1000000000000000000", r"^steps must be <= 4294967295"),
    "t_over_N": ("sizes = [16]\nt_over_N = 1e300", r"^steps must be <= 4294967295"),
    "grid.linear_until": (
        "sizes = [16]\nsteps = 4000000000\n[grid]\nlinear_until = 4000000000",
        r"^size 16 needs about .* \(16 samples x 4000000001 grid points\)",
    ),
    "grid.points_per_decade": (
        "sizes = [16]\nsteps = 3000000\n[grid]\npoints_per_decade = 500000000",
        r"^size 16 needs about .* \(16 samples x 3000001 grid points\)",  # every step
    ),
    "snapshots.steps": (
        f"sizes = [64]\nsteps = 10000000\n[snapshots]\nsteps = [{many}]\nsamples = [0]",
        r"^size 64 needs about .* 100000 snapshots of 1 samples",
    ),
    "snapshots.samples": (
        "sizes = [30000]\nsteps = 10\nsamples = 100\n[snapshots]\nsteps = [0, 5, 10]\n"
        f"samples = [{', '.join(map(str, range(100)))}]",
        r"^size 30000 needs about .* 3 snapshots of 100 samples",
    ),
    "aging.steps": (
        'sizes = [16]\nsteps = 10000000\nobservables = ["band_overlap"]\n'
        f"[aging]\nsteps = [{many}]",
        r"^size 16 needs about .* of host memory",
    ),
    "aging (default, long run)": (
        'sizes = [16]\nsteps = 4000000000000\nobservables = ["band_overlap"]',
        r"^steps must be <= 4294967295",
    ),
    "initial.cap": (
        'sizes = [16]\nsteps = 10\n[initial]\nfamily = "exponential"\ncap = 1e300\n'
        '[refresh]\nfamily = "exponential"\ncap = 1e300',
        r"^initial.cap = 1e\+300 \(exponential\) puts the densities up to level 1.05e\+306",
    ),
    "bits": ("sizes = [16]\nsteps = 10\nbits = 1000000", r"^bits must be between 1 and 32"),
    "discrete values": (
        'sizes = [16]\nsteps = 10\nbits = 20\n[initial]\nfamily = "discrete"\n'
        f"values = [{', '.join(str(i / 4096) for i in range(4096))}]\n"
        f"probabilities = [{', '.join(['0.5'] * 4096)}]",
        r"probabilities",
    ),
    "quantiles values": (
        'sizes = [16]\nsteps = 10\n[initial]\nfamily = "quantiles"\n'
        f"values = [{', '.join(str(i / 3000) for i in range(3000))}]",
        r"power of two",
    ),
}


def validate_and_plan(text: str):
    """What `jaxshear run` does before it compiles anything."""
    return planning.plan(jaxshear.Scene.from_toml_string(text), memory_budget=BUDGET)


@pytest.mark.parametrize("key", sorted(CASES))
def test_a_huge_value_is_refused_in_one_line_without_allocating(key):
    text, message = CASES[key]
    tracemalloc.start()
    try:
        with pytest.raises((SceneError, planning.RunError)) as err:
            validate_and_plan(f'name = "big"\n{text}\n')
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    text = str(err.value)
    assert "\n" not in text, text
    assert len(text) < 400, text
    assert err.match(message), text
    assert peak < PEAK, f"{key}: validating and planning allocated {peak / 2**20:.0f} MiB"


def test_a_dense_grid_costs_its_points_not_its_candidates():
    """points_per_decade far above the steps: every step is a grid point, formed without
    the 10**(i/ppd) candidates (3 billion here)."""
    tracemalloc.start()
    try:
        grid = time_grid(3_000_000, 10, 500_000_000)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    np.testing.assert_array_equal(grid, np.arange(3_000_001))
    assert peak < 4 * grid.nbytes


def naive_grid(steps, linear_until, ppd):
    """The grid's definition, every candidate listed (docs/model.md, "Time grid")."""
    lin = np.arange(min(linear_until, steps) + 1, dtype=np.int64)
    log = np.rint(10.0 ** (np.arange(int(np.ceil(np.log10(max(steps, 1)) * ppd)) + 1) / ppd))
    log = log[(log > linear_until) & (log < steps)].astype(np.int64)
    return np.unique(np.concatenate([lin, log, np.array([steps], dtype=np.int64)]))


@pytest.mark.parametrize("steps", [0, 1, 9, 10, 11, 100, 4096, 123_457, 2_048_000])
def test_the_grid_is_its_definition(steps):
    for lu in (0, 1, 10, 1000):
        for ppd in (1, 3, 10, 37, 100, 1000, 10**4, 10**5):
            np.testing.assert_array_equal(
                time_grid(steps, lu, ppd), naive_grid(steps, lu, ppd), err_msg=f"{lu} {ppd}"
            )
