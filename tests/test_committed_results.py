"""The committed experiment results still follow from their scenes.

Each committed result file is run again from its own scene (``jaxshear.scene_of``), in
memory, one size at a time, for that size's first and last samples and a shorter time.
Since sample i depends on (seed, i) only, and the short run's grid points below its last
step are the first points of the full grid, every per-sample value (at t and over the
window since the previous point) and every snapshot at a grid point or time the two
share must be bitwise equal to the committed one. The last samples matter: samples
added to a finished result later (``add_samples``) come from a run of their own.

Compiling a size's kernels costs seconds, running them for a few thousand steps much
less, so by default each file is checked at one size: the largest on the square and
tilted lattices (the most costly to produce and the most likely to have been extended
later; compiling costs about the same at every size there), the smallest on the
hierarchical lattice (compiling its recursion takes longer with every generation, several
seconds at N = 1024). Set JAXSHEAR_TEST_ALL_COMMITTED_SIZES=1 to check every other size too
(31 more compilations: a few minutes).
"""

import functools
import os
from pathlib import Path

import numpy as np
import pytest

import jaxshear

ROOT = Path(__file__).resolve().parent.parent
RESULTS = sorted(ROOT.glob("experiments/*/results/*.nc"))
K = 2  # samples checked at each end of a size's range
MAX_STEPS = 2048  # the short run's length, at most; and at most
MAX_CELL_STEPS = 2**26  # cells x steps on the square and tilted lattices
ALL_SIZES = os.environ.get("JAXSHEAR_TEST_ALL_COMMITTED_SIZES", "") == "1"


def label(path: Path) -> str:
    path = Path(path).resolve()
    experiments = ROOT / "experiments"
    return str(path.relative_to(experiments) if path.is_relative_to(experiments) else path)


@functools.cache
def committed(path: Path):
    ds = jaxshear.open_result(path)
    return ds, jaxshear.scene_of(ds)


def short_steps(scene, n: int) -> int:
    full = scene.steps_per_size[scene.sizes.index(n)]
    if scene.lattice == "hierarchical":  # a step recomputes O(branches N) bonds only
        return min(full, MAX_STEPS)
    cells = (
        n * n if scene.disorder == "site" else (n - 1) * n * (3 if scene.lattice == "square" else 2)
    )
    return min(full, MAX_STEPS, max(64, MAX_CELL_STEPS // cells))


def sample_ranges(count: int) -> list[tuple[int, int]]:
    """The first K samples and the last K (those not among the first)."""
    ranges = [(0, min(K, count))]
    if count > K:
        ranges.append((max(K, count - K), count))
    return ranges


def rerun(scene, n: int, steps: int, start: int, stop: int):
    """The scene at size n alone, samples [start, stop) of its own count, `steps` steps,
    with the snapshots that lie within that run and those samples."""
    count = scene.samples[scene.sizes.index(n)]
    snap_t = tuple(t for t in scene.snapshots.steps_for(n) if t <= steps)
    snap_q = tuple(i for i in scene.snapshots.samples if start <= i < stop)
    snapshots = (
        jaxshear.Snapshots(steps=snap_t, samples=snap_q)
        if snap_t and snap_q
        else jaxshear.Snapshots()
    )
    short = scene.replace(
        sizes=(n,),
        samples=(count,),
        steps=(steps,),
        t_over_N=None,
        snapshots=snapshots,
        aging=jaxshear.scene.Aging(steps=waiting_within(scene, n, steps)),
    )
    return jaxshear.run(short, write=False, progress=False, samples=(start, stop))


def waiting_within(scene, n: int, steps: int) -> tuple[int, ...]:
    """Size n's waiting times (in steps) that lie within a run of ``steps`` steps: the
    first ones of the full scene's (none if it asks for no two-time observable)."""
    waiting = scene.model(n).waiting_times
    kept = tuple(t for t in waiting if t <= steps)
    assert kept or not waiting, (scene.name, n, "no waiting time within the short run")
    return kept


def check_size(path: Path, n: int, **changes) -> dict:
    """Rerun size n of the committed file (its scene with ``changes``, for checking that
    this can fail) and compare; returns what was compared."""
    ds, scene = committed(path)
    assert ds.attrs["partial"] == 0, f"{label(path)} is a partial result"
    scene = scene.replace(**changes)
    full = ds.sel(size=n)
    full_t = full["t"].values
    full_t = full_t[full_t >= 0]
    per_sample = sorted(v for v in ds.data_vars if v.endswith("_per_sample"))
    assert per_sample, f"{label(path)} has no per-sample variables"
    steps = short_steps(scene, n)
    count = int(ds["n_samples"].sel(size=n))
    assert int(ds["first_sample"].sel(size=n)) == 0
    assert count == scene.samples[scene.sizes.index(n)]
    compared = {"points": 0, "samples": [], "snapshots": 0, "steps": steps}
    for start, stop in sample_ranges(count):
        got = rerun(scene, n, steps, start, stop).sel(size=n)
        t = got["t"].values
        assert t[-1] == steps
        # the short grid below its last step is the start of the full grid
        np.testing.assert_array_equal(t[:-1], full_t[: len(t) - 1])
        shared, i_got, i_full = np.intersect1d(t, full_t, return_indices=True)
        assert len(shared) >= len(t) - 1, (label(path), n, shared)
        assert len(shared) > K, (label(path), n, shared)
        ids = list(range(start, stop))
        np.testing.assert_array_equal(got["sample"].values, ids)
        assert sorted(v for v in got.data_vars if v.endswith("_per_sample")) == per_sample
        kept = len(waiting_within(scene, n, steps))
        for name in per_sample:
            # windows too: a shared last point ends the same window (t_prev, t] in both
            # grids, since the points below it are the same; the two-time observables at
            # the waiting times within the short run (the first ones)
            want = full[name].sel(sample=ids)
            if "waiting_time" in want.dims:
                want = want.isel(waiting_time=slice(0, kept))
            np.testing.assert_array_equal(
                got[name].values[:, i_got],
                want.values[:, i_full],
                err_msg=f"{label(path)} N={n} samples {start}..{stop - 1} {name}",
            )
        snap = f"snapshots_N{n}"
        wanted = len([t for t in scene.snapshots.steps_for(n) if t <= steps]) * len(
            [i for i in scene.snapshots.samples if start <= i < stop]
        )
        assert (snap in got) == (wanted > 0), (label(path), n, snap)
        if snap in got:
            times, qs = f"snapshot_t_N{n}", f"snapshot_sample_N{n}"
            when = got[times].values
            assert set(when) <= set(full[times].values)
            np.testing.assert_array_equal(
                got[snap].values,
                full[snap].sel({times: when, qs: got[qs].values}).values,
                err_msg=f"{label(path)} N={n} {snap}",
            )
            assert got[snap].shape[0] * got[snap].shape[1] == wanted
            compared["snapshots"] += wanted
        compared["points"] += len(shared)
        compared["samples"] += ids
    return compared


def default_size(path: Path) -> int:
    scene = committed(path)[1]
    return min(scene.sizes) if scene.lattice == "hierarchical" else max(scene.sizes)


# the finite-temperature scenes share their code path (the Gibbs band in float32): the
# default suite checks one of them (T = 0.1), the extended checks the others
EXTENDED = {
    f"temperature/results/{p.name}" for p in RESULTS if p.parent.parent.name == "temperature"
}
EXTENDED -= {"temperature/results/temp_T0p1.nc"}
TEMPERATURES = ("0", "0p01", "0p03", "0p1", "0p3", "1", "3", "10")


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.extended) if label(p) in EXTENDED else p for p in RESULTS],
    ids=label,
)
def test_committed_result_follows_from_its_scene(path):
    check_size(path, default_size(path))


OTHER_SIZES = [
    (path, n) for path in RESULTS for n in committed(path)[1].sizes if n != default_size(path)
]


@pytest.mark.skipif(not ALL_SIZES, reason="set JAXSHEAR_TEST_ALL_COMMITTED_SIZES=1")
@pytest.mark.parametrize(
    ("path", "n"), OTHER_SIZES, ids=lambda v: label(v) if isinstance(v, Path) else f"N{v}"
)
def test_committed_result_follows_from_its_scene_at_every_other_size(path, n):
    check_size(path, n)


def test_the_committed_results_are_all_there():
    # the checks above are parametrized by the files found: none found would check nothing
    assert {label(p) for p in RESULTS} >= {
        "paper/results/fig2_fig3.nc",
        "paper/results/fig4.nc",
        "paper/results/variant_square_bond.nc",
        "paper/results/variant_tilted_bond.nc",
        "paper/results/variant_tilted_site.nc",
        "hierarchical/results/hier_b2s2.nc",
        "hierarchical/results/hier_b2s3.nc",
        "hierarchical/results/hier_b3s2.nc",
        "aging/results/aging_square_site.nc",
        "aging/results/aging_tilted_site.nc",
        "aging/results/aging_hierarchical.nc",
        "aging/results/aging_density_correlation.nc",
        *(f"temperature/results/temp_T{t}.nc" for t in TEMPERATURES),
    }
