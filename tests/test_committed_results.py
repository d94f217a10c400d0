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
import re
import warnings
from pathlib import Path

import jaxlib
import numpy as np
import pytest

import jaxshear
from jaxshear.core import machine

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
    steps = min(full, MAX_STEPS, max(64, MAX_CELL_STEPS // cells))
    waiting = scene.model(n).waiting_times
    if waiting and waiting[0] > steps:  # reach the first waiting time and a grid point past it
        steps = min(full, -(-5 * waiting[0] // 4))
    return steps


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
        aging=jaxshear.files.tables.Aging(steps=waiting_within(scene, n, steps)),
    )
    return jaxshear.run(short, write=False, samples=(start, stop))


def waiting_within(scene, n: int, steps: int) -> tuple[int, ...]:
    """Size n's waiting times (in steps) that lie within a run of ``steps`` steps: the
    first ones of the full scene's (none if it asks for no two-time observable)."""
    waiting = scene.model(n).waiting_times
    kept = tuple(t for t in waiting if t <= steps)
    assert kept or not waiting, (scene.name, n, "no waiting time within the short run")
    return kept


SIGMAS = 4  # after the trajectories part: within 4 standard deviations of the file's


def may_part(ds, scene) -> str | None:
    """Why a rerun of this file may part from it (None: it must be bitwise equal).

    The reproducibility contract (docs/randomness.md): integer and min-plus arithmetic give
    the same bits on every machine; the Gibbs band's float exp and log (T > 0) on the same
    ISA level, jaxlib and optimisation level only. So a T > 0 rerun may part from a file
    made with another ISA level or jaxlib, from one that does not record its ISA level,
    and in a process that sets its own optimisation level."""
    if not scene.model(scene.sizes[0]).isa_dependent:
        return None
    here = {"xla_cpu_isa": machine.xla_cpu_isa(), "jaxlib_version": jaxlib.__version__}
    there = {k: str(ds.attrs.get(k, "unrecorded")) for k in here}
    why = [f"{k} {there[k]} (here {here[k]})" for k in here if there[k] != here[k]]
    # an optimisation level of its own (the suite's: conftest.QUICK_COMPILE) may fuse
    # multiply-adds otherwise than the default that made the file
    level = re.findall(r"--xla_backend_optimization_level=(\d+)", os.environ.get("XLA_FLAGS", ""))
    if level:
        why.append(f"compiled here with --xla_backend_optimization_level={level[-1]}")
    return ", ".join(why) or None


def compare(got, want, ensemble, allowed, where) -> list[int | None]:
    """Per rerun sample, the index of the first point where it differs from the file
    (None: bitwise equal everywhere). Differences are refused unless ``allowed`` (see
    :func:`may_part`). Then the sample's mean from that point to the end must lie within
    SIGMAS standard deviations of the same mean over the file's samples: the larger of
    the spread of the file's samples' means (ddof 1), the spread of its points over
    sqrt(points) (what independent points would give: 8 samples resolve a spread only
    roughly) and the resolution of its values (where they agree). A pointwise rule would
    judge an intermittent observable (the overlap at high T: mostly 0, now and then
    large) by a spread that 8 samples do not resolve at one point.
    got, want: (samples, points, ...) of the rerun and of the file's same samples;
    ensemble: (all samples, points, ...) of the file."""
    if allowed is None:
        np.testing.assert_array_equal(got, want, err_msg=where)
    same = (got == want) | (np.isnan(got) & np.isnan(want))
    same = same.reshape(*same.shape[:2], -1).all(axis=2)  # (samples, points)
    # the observable's resolution as the file shows it (the smallest step between its
    # values: 1/N for a fraction of columns)
    values = np.unique(ensemble[np.isfinite(ensemble)])
    steps = np.diff(values)
    floor = steps[steps > 0].min() if (steps > 0).any() else 0.0
    parted = []
    for i in range(got.shape[0]):
        bad = np.flatnonzero(~same[i])
        if not bad.size:
            parted.append(None)
            continue
        p = int(bad[0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN stays NaN
            mine = np.nanmean(got[i, p:], axis=0)
            theirs = np.nanmean(ensemble[:, p:], axis=1)
            mean = np.nanmean(theirs, axis=0)
            # the spread of the file's means, and at least that of independent points
            # (8 samples resolve a spread only roughly)
            spread = ensemble[:, p:] - np.nanmean(ensemble[:, p:], axis=0)
            points = np.sum(np.isfinite(got[i, p:]), axis=0)
            pooled = np.nanstd(spread, axis=(0, 1), ddof=1) / np.sqrt(np.maximum(points, 1))
            sd = np.maximum(np.maximum(np.nanstd(theirs, axis=0, ddof=1), pooled), floor)
        off = np.isnan(mine) != np.isnan(mean)
        z = np.abs(mine - mean) / np.where(sd > 0, sd, np.inf)
        z = np.where(np.isnan(mine) | (sd == 0) & (mine == mean), 0.0, z)
        assert not (off | (z > SIGMAS)).any(), (
            f"{where}: sample {i} parts from the file at point {p} (allowed: {allowed}), and "
            f"its mean from there lies {np.nanmax(z):.1f} standard deviations from the "
            f"file's samples' (at most {SIGMAS} allowed)"
        )
        parted.append(p)
    return parted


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
    compared = {"points": 0, "samples": [], "snapshots": 0, "steps": steps, "parted": {}}
    allowed = may_part(ds, scene)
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
            ensemble = full[name]
            if "waiting_time" in ensemble.dims:
                ensemble = ensemble.isel(waiting_time=slice(0, kept))
            where = f"{label(path)} N={n} samples {start}..{stop - 1} {name}"
            parted = compare(
                got[name].values[:, i_got],
                ensemble.sel(sample=ids).values[:, i_full],
                ensemble.values[:, i_full],
                allowed,
                where,
            )
            for i, p in zip(ids, parted, strict=True):
                if p is not None:
                    first = int(shared[p])
                    compared["parted"][i] = min(compared["parted"].get(i, first), first)
        snap = f"snapshots_N{n}"
        # fields after the trajectories part (at the first differing grid point or
        # later) differ too: compared are those before it
        before = min(compared["parted"].values(), default=steps + 1)
        wanted = len([t for t in scene.snapshots.steps_for(n) if t <= steps]) * len(
            [i for i in scene.snapshots.samples if start <= i < stop]
        )
        assert (snap in got) == (wanted > 0), (label(path), n, snap)
        if snap in got:
            times, qs = f"snapshot_t_N{n}", f"snapshot_sample_N{n}"
            when = got[times].values
            assert set(when) <= set(full[times].values)
            early = when < before
            np.testing.assert_array_equal(
                got[snap].values[:, early],
                full[snap].sel({times: when[early], qs: got[qs].values}).values,
                err_msg=f"{label(path)} N={n} {snap}",
            )
            assert got[snap].shape[0] * got[snap].shape[1] == wanted
            compared["snapshots"] += wanted
        compared["points"] += len(shared)
        compared["samples"] += ids
    return compared


def default_size(path: Path) -> int:
    """The size a file is checked at: the largest, except on the hierarchical lattice and
    at T > 0 (the Gibbs band costs 9-15 times a step at T = 0), where the smallest."""
    scene = committed(path)[1]
    if scene.lattice == "hierarchical" or scene.temperature > 0:
        return min(scene.sizes)
    return max(scene.sizes)


# the finite-temperature scenes share their code path (the Gibbs band in float32): the
# default suite checks one of them (T = 0.1, at its smallest size), the extended the others
EXTENDED = {
    f"temperature/results/{p.name}" for p in RESULTS if p.parent.parent.name == "temperature"
}
# issue 28's studies share their code paths with the files above (and the walls their
# NumPy check, tests/test_walls.py): the extended pass reruns them
ISSUE_28 = ("paired_", "anneal_", "aging_long", "hier_late", "walls", "ages_")
EXTENDED |= {label(p) for p in RESULTS if p.name.startswith(ISSUE_28)}
EXTENDED -= {"temperature/results/paired_T0p1.nc"}
# so do these with a file of their code path in the default pass: the hierarchical
# lattice's other b, s (hier_b2s2 default), the tilted bond variant (the tilted site and
# square bond variants default), and the tilted and density-correlation aging scenes
# (aging_square_site default; the two-time observables against the NumPy reference in
# test_dynamics.py and their definitions in test_aging.py)
EXTENDED |= {
    "hierarchical/results/hier_b2s3.nc",
    "hierarchical/results/hier_b3s2.nc",
    "paper/results/variant_tilted_bond.nc",
    "aging/results/aging_tilted_site.nc",
    "aging/results/aging_density_correlation.nc",
}
TEMPERATURES = ("0", "0p1", "0p15", "0p175", "0p2", "0p25", "0p3", "0p35", "0p45", "0p6", "1")
ANNEALING = ("0", "0p003", "0p01", "0p03")


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.extended) if label(p) in EXTENDED else p for p in RESULTS],
    ids=label,
)
def test_committed_result_follows_from_its_scene(path, record_property):
    report(path, check_size(path, default_size(path)), record_property)


def report(path, compared, record_property) -> None:
    """Say how the rerun compared (the suite's summary lists it: conftest.py)."""
    parted = compared["parted"]
    if not parted:
        how = "bit for bit"
    else:
        firsts = ", ".join(f"sample {i} at t = {t}" for i, t in sorted(parted.items()))
        how = (
            f"bit for bit up to where the trajectories part ({firsts}; "
            f"{may_part(*committed(path))}), then each sample's mean within {SIGMAS} standard "
            "deviations of the file's samples"
        )
    record_property("committed_result", f"{label(path)}: {how}")


OTHER_SIZES = [
    (path, n) for path in RESULTS for n in committed(path)[1].sizes if n != default_size(path)
]


@pytest.mark.skipif(not ALL_SIZES, reason="set JAXSHEAR_TEST_ALL_COMMITTED_SIZES=1")
@pytest.mark.parametrize(
    ("path", "n"), OTHER_SIZES, ids=lambda v: label(v) if isinstance(v, Path) else f"N{v}"
)
def test_committed_result_follows_from_its_scene_at_every_other_size(path, n, record_property):
    report(path, check_size(path, n), record_property)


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
        *(f"temperature/results/paired_T{t}.nc" for t in TEMPERATURES),
        *(f"temperature/results/anneal_T{t}.nc" for t in ANNEALING),
        "aging/results/aging_long.nc",
        "aging/results/aging_long_N256.nc",
        "hierarchical/results/hier_late.nc",
        "jumps/results/walls.nc",
        "ages/results/ages_N256.nc",
        "ages/results/ages_N512.nc",
    }


def test_the_comparison_refuses_what_the_contract_does_not_allow():
    """compare() on made-up numbers: a difference where the bits must agree fails; where
    trajectories may part, a sample that parts and stays with the ensemble passes and one
    that leaves it fails."""
    rng = np.random.default_rng(0)
    ensemble = rng.normal(1.0, 0.1, size=(8, 20))
    want = ensemble[:2].copy()
    assert compare(want.copy(), want, ensemble, None, "same") == [None, None]
    parted = want.copy()
    parted[1, 12:] = rng.normal(1.0, 0.1, size=8)  # another trajectory of the same law
    with pytest.raises(AssertionError):
        compare(parted, want, ensemble, None, "bitwise")
    assert compare(parted, want, ensemble, "another ISA", "parted") == [None, 12]
    far = parted.copy()
    far[1, 12:] += 0.5  # 5 standard deviations of one point, more of the mean
    with pytest.raises(AssertionError, match="standard deviations"):
        compare(far, want, ensemble, "another ISA", "far")
