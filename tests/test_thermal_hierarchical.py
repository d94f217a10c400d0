"""The Gibbs band on the hierarchical (diamond) lattice (issue 17): log Z of the block
free-energy recursion against the brute-force sum over every path, sampled path
frequencies against the exact Gibbs probabilities (chi-square), the limits T -> 0 and
T -> infinity, the same bands for any batch and after a resume, the memory it counts, and
the dynamics."""

import itertools
import math
from collections import Counter

import numpy as np
import pytest
from conftest import StopAfter, assert_same_dataset, simulate_kw
from scipy import stats

import jaxshear
from jaxshear.runs.runner import Checkpointing, run

ALPHA = 1e-3  # significance level of the chi-square tests (fixed seeds: deterministic)


def all_paths(n, s, b):
    """Every path of the diamond lattice of n generations as its rows y(X), X = 0..s**n - 1,
    by the definition: a block of level k chooses one of its b branches, each of whose s
    segments is a block of level k + 1 (the block at (X0, Y0) of level k spans
    s**(n-k) positions and b**(n-k) rows; its child (sigma, beta) starts at
    X0 + sigma s**(n-k-1), Y0 + beta b**(n-k-1)); a block of level n is one bond."""

    def paths(k, y0):
        if k == n:
            return [(y0,)]
        out = []
        for beta in range(b):
            child = paths(k + 1, y0 + beta * b ** (n - k - 1))
            for parts in itertools.product(child, repeat=s):
                out.append(tuple(y for part in parts for y in part))
        return out

    return paths(0, 0)


def brute_force(field, n, s, b, t, objective="min"):
    paths = all_paths(n, s, b)
    x = np.arange(s**n)
    e = np.array([field[x, list(p)].sum() for p in paths])
    a = (e if objective == "max" else -e) / t
    log_z = float(a.max() + np.log(np.sum(np.exp(a - a.max()))))
    return paths, e, log_z


GEOMETRIES = [(2, 2, 2), (2, 2, 3), (3, 2, 2), (2, 3, 2)]  # (n, s, b)


@pytest.mark.parametrize(("n", "s", "b"), GEOMETRIES)
def test_log_z_is_the_sum_over_every_path(n, s, b):
    f = np.random.default_rng(n + 10 * s + 100 * b).random((s**n, b**n))
    paths, e, _ = brute_force(f, n, s, b, 1.0)
    assert len(paths) == b ** sum(s**k for k in range(n))  # every path, once
    assert len(set(paths)) == len(paths)
    ground = jaxshear.find_band(f, "hierarchical", "bond", branches=b, segments=s)
    assert tuple(ground.rows) == paths[int(np.argmin(e))]  # the geometry is the library's
    for t, objective in ((0.05, "min"), (0.7, "min"), (3.0, "max")):
        _, _, want = brute_force(f, n, s, b, t, objective)
        kw = {"branches": b, "segments": s, "temperature": t, "objective": objective}
        got = jaxshear.partition_function(f, "hierarchical", "bond", **kw)
        assert math.isclose(got, want, rel_tol=1e-12), (t, objective, got, want)
        got32 = jaxshear.partition_function(f, "hierarchical", "bond", dtype="float32", **kw)
        assert math.isclose(got32, want, rel_tol=1e-5), (t, objective, got32, want)


@pytest.mark.parametrize(("objective", "t"), [("min", 0.3), ("max", 0.5), ("min", 1e8)])
def test_sampled_paths_follow_the_gibbs_probabilities(objective, t):
    """Chi-square of the frequencies of the 128 paths of n = 3, s = 2, b = 2 against
    exp(-E / T) / Z (exp(+E / T) for max); T = 1e8: every path equally likely."""
    n, s, b, draws = 3, 2, 2, 40_000
    f = np.random.default_rng(7).random((s**n, b**n))
    paths, e, log_z = brute_force(f, n, s, b, t, objective)
    p = np.exp((e if objective == "max" else -e) / t - log_z)
    got = jaxshear.sample_bands(
        f,
        "hierarchical",
        "bond",
        branches=b,
        segments=s,
        temperature=t,
        objective=objective,
        samples=draws,
        seed=5,
    )
    assert math.isclose(got.log_z, log_z, rel_tol=1e-12)
    counts = Counter(tuple(r) for r in got.rows)
    assert set(counts) <= set(paths)
    observed = np.array([counts[q] for q in paths])
    x = np.arange(s**n)
    np.testing.assert_allclose(got.energy, f[x, got.rows].sum(axis=1), rtol=1e-12)
    assert stats.chisquare(observed, p * draws).pvalue > ALPHA


@pytest.mark.parametrize(("dtype", "t"), [("float64", 1e-9), ("float32", 1e-7)])
def test_small_temperature_gives_the_minimal_path(dtype, t):
    f = np.random.default_rng(2).random((27, 8)).astype(np.float32)  # s = 3, b = 2, n = 3
    want = jaxshear.find_band(f, "hierarchical", "bond", branches=2, segments=3).rows
    got = jaxshear.sample_bands(
        f, "hierarchical", "bond", branches=2, segments=3, temperature=t, samples=8, dtype=dtype
    )
    assert np.all(got.rows == want[None, :])
    assert np.isfinite(got.log_z)


def test_the_draws_depend_on_the_field_alone(tmp_path):
    """Any batch size, and a run stopped and resumed (its state derived from the field
    again), give the same bands bit for bit (float32)."""
    s = jaxshear.Scene(
        name="warm_hier",
        lattice="hierarchical",
        disorder="bond",
        sizes=(8,),
        samples=3,
        steps=60,
        seed=9,
        temperature=0.1,
        arithmetic="float32",
        observables=("band_density", "band_hash", "free_energy"),
    )
    whole = run(s, output=tmp_path / "whole.nc", execution=jaxshear.Execution(chunk=16))
    ones = run(s, write=False, execution=jaxshear.Execution(chunk=16, batch_size=1))
    assert_same_dataset(ones, whole, attrs=False)
    out = tmp_path / "resumed.nc"
    ck = Checkpointing(every_chunks=1, every_minutes=None)
    partial = run(
        s, output=out, checkpoint=ck, stop=StopAfter(2), execution=jaxshear.Execution(chunk=16)
    )
    assert partial.attrs["partial"] == 1
    done = run(s, output=out, checkpoint=ck, resume=True, execution=jaxshear.Execution(chunk=16))
    assert_same_dataset(done, whole, attrs=False)


def test_the_dynamics_at_a_temperature():
    """At T -> 0 the hierarchical Gibbs dynamics is the T = 0 dynamics (same bands); at
    T > 0 the free energy is that of partition_function of the same field, and the band's
    energy excess over the ground state (find_band) is >= 0 and positive somewhere."""
    kw = {"samples": 2, "steps": 40, "seed": 1, "linear_until": 40}
    zero = simulate_kw("hierarchical", "bond", 8, observables=["band_hash"], **kw)
    cold = simulate_kw(
        "hierarchical",
        "bond",
        8,
        observables=["band_hash"],
        temperature=1e-9,
        arithmetic="float64",
        **kw,
    )
    np.testing.assert_array_equal(cold.values["band_hash"], zero.values["band_hash"])
    t = 0.05
    warm = simulate_kw(
        "hierarchical",
        "bond",
        8,
        temperature=t,
        snapshot_steps=list(range(0, 41, 8)),
        snapshot_samples=[0, 1],
        observables=["band_density", "band_energy_excess", "free_energy"],
        **kw,
    )
    excess = warm.values["band_energy_excess"]
    assert np.all(excess >= 0)
    assert np.any(excess > 0)
    for s in range(2):
        for i, step in enumerate(range(0, 41, 8)):
            field = warm.snapshots[s, i]
            z = jaxshear.partition_function(field, "hierarchical", "bond", temperature=t)
            assert math.isclose(warm.values["free_energy"][s, step], -t * z / 8, rel_tol=1e-12)
            ground = jaxshear.find_band(field, "hierarchical", "bond").energy
            got = warm.values["band_density"][s, step] - excess[s, step]
            assert math.isclose(got, ground / 8, rel_tol=1e-12)


def test_the_memory_counts_the_free_energies_not_a_kept_pyramid():
    from jaxshear.ensemble import memory

    cold = jaxshear.model("hierarchical", "bond", 64, arithmetic="float32")
    warm = jaxshear.model("hierarchical", "bond", 64, arithmetic="float32", temperature=0.5)
    assert memory.pyramid_bytes(cold) > 0
    assert memory.thermal_bytes(cold) == 0
    assert memory.pyramid_bytes(warm) == 0  # no pyramid is kept across steps at T > 0
    assert memory.thermal_bytes(warm) == memory.pyramid_bytes(cold)  # float32 blocks, per step
    square = jaxshear.model("square", "site", 64, temperature=0.5)  # exact: float64 densities
    assert memory.thermal_bytes(square) == 8 * (64 * 64 + 64 * 64)
