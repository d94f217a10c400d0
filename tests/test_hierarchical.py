"""The hierarchical (diamond) lattice: brute force, the incremental update, the dynamics
against a NumPy reference, and the same guarantees as the other lattices."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from conftest import StopAfter, assert_same_dataset

import jaxshear
from jaxshear.bands import hierarchical as H
from jaxshear.core import rng

GEOMETRIES = [(1, 2, 2), (2, 2, 2), (3, 2, 2), (2, 3, 2), (2, 2, 3), (3, 3, 2), (2, 3, 3)]


@pytest.mark.parametrize(("n", "s", "b"), GEOMETRIES)
def test_band_is_the_brute_force_minimum_with_the_tie_rule(n, s, b):
    rng_np = np.random.default_rng(n * 100 + s * 10 + b)
    for trial in range(8):
        levels = 3 if trial % 2 else 10**6
        field = rng_np.integers(0, levels, size=(s**n, b**n))
        rows, energy = ref.hierarchical_band(field, n, s, b)
        band = jaxshear.find_band(field, "hierarchical", "bond", branches=b, segments=s)
        np.testing.assert_array_equal(band.rows, rows)
        assert band.energy == energy


@pytest.mark.parametrize(
    ("n", "s", "b"),
    [(3, 2, 2), (4, 2, 3), (3, 3, 2), pytest.param(6, 2, 2, marks=pytest.mark.extended)],
)
def test_incremental_update_equals_the_full_recursion_at_every_step(n, s, b):
    rng_np = np.random.default_rng(1)
    with jax.enable_x64(True):
        field = jnp.asarray(rng_np.integers(0, 4, size=(s**n, b**n)))  # tie-heavy
        pyr = H.full_recursion(field, n, s, b)
        update = jax.jit(lambda p, bl, v: H.update(p, bl, v, n, s, b))
        full_recursion = jax.jit(lambda f: H.full_recursion(f, n, s, b))
        band_blocks = jax.jit(lambda p, f: H.band_blocks(p, f, n, s, b))
        for _ in range(150):
            blocks = band_blocks(pyr, field)
            new = jnp.asarray(rng_np.integers(0, 4, size=s**n))
            field = field.at[jnp.arange(s**n), blocks.rows].set(new)
            pyr = update(pyr, blocks, new)
            full = full_recursion(field)
            np.testing.assert_array_equal(np.asarray(pyr.costs), np.asarray(full.costs))


@pytest.mark.parametrize(("n", "s", "b"), [(1, 2, 2), (3, 2, 2), (2, 3, 2), (3, 2, 3)])
def test_pyramid_levels_are_the_plain_recursion_in_block_order(n, s, b):
    rng_np = np.random.default_rng(2)
    field = rng_np.integers(0, 5, size=(s**n, b**n))
    with jax.enable_x64(True):
        pyr = H.full_recursion(jnp.asarray(field), n, s, b)
        blocks = H.band_blocks(pyr, jnp.asarray(field), n, s, b)
    off = H.offsets(n, s, b)
    level = field
    for k in range(n - 1, -1, -1):  # the recursion of docs/model.md on (s**k, b**k) arrays
        sums = level.reshape(s**k, s, b**k, b).sum(axis=1)
        level = sums.min(axis=-1)
        level_k = pyr.costs[off[k] : off[k] + (s * b) ** k]  # level 0 is padded
        costs = np.asarray(H.from_block_order(level_k, k, s, b))
        np.testing.assert_array_equal(costs, level)
        flat = H.to_block_order(jnp.asarray(level), k, s, b)
        np.testing.assert_array_equal(np.asarray(flat), np.asarray(level_k))
        x = np.arange(s**k)
        y = np.asarray(blocks.rows).reshape(s**k, -1)[:, 0] // b ** (n - k)  # the band's blocks
        np.testing.assert_array_equal(np.asarray(pyr.costs[off[k] + blocks.index[k]]), costs[x, y])
        np.testing.assert_array_equal(np.asarray(blocks.choice[k]), sums[x, y].argmin(axis=-1))


@pytest.mark.parametrize(("n", "s", "b"), [(3, 2, 2), (2, 3, 2)])
def test_dynamics_match_a_numpy_reference_step_by_step(n, s, b):
    steps, seed, bits = 200, 4, 20
    size = s**n
    res = jaxshear.simulate(
        jaxshear.model("hierarchical", "bond", size, branches=b, segments=s),
        samples=2,
        steps=steps,
        seed=seed,
        record=jaxshear.Record(linear_until=steps, final=True),
    )
    shape = (s**n, b**n)
    n_off = s**n * b**n - size
    scale = 2.0 ** (bits + 1)
    for sample in range(2):
        with jax.enable_x64(True):
            key = rng.sample_key(jnp.int64(seed), sample)
            m = np.asarray(rng.initial_words(key, shape)).astype(np.int64) >> (32 - bits)
            prev = None
            for t in range(steps + 1):
                rows, e = ref.hierarchical_band_recursive(m, n, s, b)
                off = int(m.sum()) - int(e)
                assert res.values["band_density"][sample, t] == (2 * e + size) / (scale * size)
                assert res.values["mean_density"][sample, t] == (2 * off + n_off) / (scale * n_off)
                if prev is not None:
                    assert res.values["hamming_distance"][sample, t] == np.sum(rows != prev)
                prev = rows
                if t < steps:
                    w = np.asarray(rng.refresh_words(key, jnp.int64(t), size)).astype(np.int64)
                    m[np.arange(size), rows] = w >> (32 - bits)
        np.testing.assert_array_equal(res.final_levels[sample], m)


def test_exactness_monotone_and_batch_invariance():
    kw = {"samples": 5, "steps": 400, "seed": 9}
    kw["record"] = jaxshear.Record(final=True, linear_until=400)
    whole = jaxshear.simulate(jaxshear.model("hierarchical", "bond", 16), **kw)
    assert np.all(np.diff(whole.values["mean_density"], axis=1) >= 0)
    np.testing.assert_array_equal(whole.final_total, whole.final_levels.reshape(5, -1).sum(1))
    for batch, chunk in [(1, 256), (2, 37)]:
        execution = jaxshear.Execution(batch_size=batch, chunk=chunk)
        part = jaxshear.simulate(
            jaxshear.model("hierarchical", "bond", 16), execution=execution, **kw
        )
        for name in whole.values:
            np.testing.assert_array_equal(part.values[name], whole.values[name])
        np.testing.assert_array_equal(part.final_levels, whole.final_levels)
    f32 = jaxshear.simulate(
        jaxshear.model("hierarchical", "bond", 16, arithmetic="float64", bits=32), **kw
    )
    e32 = jaxshear.simulate(
        jaxshear.model("hierarchical", "bond", 16, arithmetic="exact", bits=32), **kw
    )
    for name in f32.values:
        np.testing.assert_array_equal(f32.values[name], e32.values[name])


def test_a_hierarchical_scene_runs_checkpoints_and_resumes(tmp_path):
    from jaxshear.runs.runner import Checkpointing, run

    scene = jaxshear.Scene(
        name="h",
        lattice="hierarchical",
        disorder="bond",
        sizes=(8, 16),
        samples=3,
        t_over_N=40.0,
        snapshots={"steps": [50]},
    )
    whole = run(scene, output=tmp_path / "whole.nc", execution=jaxshear.Execution(batch_size=2))
    out = tmp_path / "h.nc"

    ck = Checkpointing(every_chunks=1, every_minutes=None)
    run(
        scene,
        output=out,
        checkpoint=ck,
        stop=StopAfter(4),
        execution=jaxshear.Execution(batch_size=2, chunk=64),
    )
    done = run(
        scene,
        output=out,
        checkpoint=ck,
        resume=True,
        execution=jaxshear.Execution(batch_size=2, chunk=64),
    )
    assert_same_dataset(done, whole)
    assert done["snapshots_N16"].dims == ("snapshot_sample_N16", "snapshot_t_N16", "x_N16", "y_N16")


def test_bad_hierarchical_input_is_refused():
    with pytest.raises(ValueError, match=r"length \(N\) must be a power s\*\*n"):
        jaxshear.simulate(jaxshear.model("hierarchical", "bond", 12))
    with pytest.raises(ValueError, match=r"disorder must be 'bond' on the hierarchical"):
        jaxshear.simulate(jaxshear.model("hierarchical", "site", 8))
    with pytest.raises(
        ValueError, match=r"^observables: band_jump is not defined on the hierarchical lattice"
    ):
        jaxshear.simulate(jaxshear.model("hierarchical", "bond", 8, observables=["band_jump"]))
    with pytest.raises(
        ValueError, match=r"band_jump and band_displacement are not defined on the hierarchical"
    ):
        jaxshear.simulate(
            jaxshear.model(
                "hierarchical", "bond", 8, observables=["band_displacement", "band_jump"]
            )
        )
    with pytest.raises(ValueError, match=r"branches \(b\) and segments \(s\) must be >= 2"):
        jaxshear.simulate(jaxshear.model("hierarchical", "bond", 8, branches=1))


def test_band_hash_is_defined_on_the_hierarchical_lattice():
    """The hash changes exactly when the band moves (Hamming distance > 0)."""
    r = jaxshear.simulate(
        jaxshear.model(
            "hierarchical", "bond", size=8, observables=("band_hash", "hamming_distance")
        ),
        samples=4,
        steps=10,
    )
    moved = r.values["hamming_distance"][:, 1:] > 0
    changed = np.diff(r.values["band_hash"], axis=1) != 0
    np.testing.assert_array_equal(changed, moved)
    assert moved.any()
    assert (~moved).any()
