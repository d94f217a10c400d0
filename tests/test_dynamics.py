"""Band-refresh dynamics: against the NumPy reference, invariances, exactness, the paper."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from conftest import assert_same_simulation, some_variants

import jaxshear
from jaxshear.core import rng
from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics import Model
from jaxshear.dynamics.observables import defined_on


def words_of(seed, sample, shape=None, step=None, n=None, zone=0):
    """Canonical words, drawn through the documented key derivation (with a refresh zone
    of width ``zone``: the band's words, then those of each offset beside it)."""
    with jax.enable_x64(True):
        key = rng.sample_key(jnp.int64(seed), sample)
        if shape is not None:
            return np.asarray(rng.initial_words(key, shape))
        band = np.asarray(rng.refresh_words(key, jnp.int64(step), n))
        if not zone:
            return band
        beside = [rng.zone_words(key, jnp.int64(step), p, n) for p in range(2 * zone)]
        return [band] + [np.asarray(w) for w in beside]


def level_of(values, bits):
    return np.floor(values * 2.0**bits).astype(np.int64)


WAITING = (0, 7, 40, 299)
REFRESH_K = (1, 2, 4, 8, 16, 32, 64)


@pytest.mark.parametrize(
    ("lattice", "disorder"), some_variants(("square", "site"), ("tilted", "bond"))
)
def test_matches_numpy_reference_step_by_step(lattice, disorder):
    matches_numpy_reference(lattice, disorder, 0, 300)


@pytest.mark.parametrize(
    ("lattice", "zone", "width"),
    [
        ("square", 2, 6),
        ("tilted", 1, 6),
        pytest.param("square", 1, 6, marks=pytest.mark.extended),
        pytest.param("tilted", 2, 10, marks=pytest.mark.extended),  # Wc = 5: 2w + 1 sites
    ],
)
def test_a_refresh_zone_matches_numpy_reference_step_by_step(lattice, zone, width):
    """A refresh zone of width w > 0 (the w sites on either side of the band's site in
    each column get fresh draws too) against the NumPy reference, every observable: the
    carries read the refreshed cells from the rule (persistence, ages, counts, the
    correlation's fields, the total behind the mean density). w = 0 is the test above."""
    matches_numpy_reference(lattice, "site", zone, 120, width)


def matches_numpy_reference(lattice, disorder, zone, steps, width=6):
    length, seed, bits = 9, 5, 20
    lat = Lattice(lattice, disorder, length, width)
    res = jaxshear.simulate(
        jaxshear.model(
            lattice,
            disorder,
            length=length,
            width=width,
            observables=defined_on(lat),
            waiting_times=WAITING,
            refresh_width=zone,
        ),
        samples=2,
        steps=steps,
        seed=seed,
        record=jaxshear.Record(linear_until=steps, final=True, snapshot_steps=(0, 17, steps)),
    )
    assert np.array_equal(res.t, np.arange(steps + 1))
    n_band = lat.band_cells
    n_off = lat.n_cells - n_band
    scale = 2.0 ** (bits + 1)
    for s in range(2):
        m0 = np.asarray(words_of(seed, s, shape=lat.public_shape)) >> (32 - bits)
        dyn = ref.Dynamics(m0, lattice, disorder, bits, zone)
        stored, fields = {}, {}
        valid = lat.valid_mask()
        last = np.full(lat.public_shape, -1)  # the step of each cell's last refresh
        count = np.zeros(lat.public_shape, np.int64)  # and its number of refreshes
        n_cells = int(valid.sum())
        for t in range(steps + 1):
            for i, tw in enumerate(WAITING):  # p(t_w, t): not refreshed in t_w..t-1
                got = res.values["persistence"][s, t, i]
                want = np.sum(valid & (last < tw)) / n_cells if t >= tw else np.nan
                np.testing.assert_equal(got, want)
            ages = t - last[valid]  # t + 1 where not refreshed yet
            hist = np.bincount(np.floor(np.log2(ages)).astype(int), minlength=33)
            np.testing.assert_array_equal(res.values["age_distribution"][s, t], hist / n_cells)
            for i, k in enumerate(REFRESH_K):
                assert (
                    res.values["refresh_count"][s, t, i] == np.sum(valid & (count >= k)) / n_cells
                )
            if t in WAITING:  # the field at t_w, for C(t_w, t)
                fields[t] = dyn.m[valid].astype(object)
            for i, tw in enumerate(WAITING):  # C(t_w, t): the connected correlation
                got = res.values["density_correlation"][s, t, i]
                if t < tw:
                    assert np.isnan(got)
                    continue
                a, b = fields[tw], dyn.m[valid].astype(object)
                num = n_cells * np.sum(a * b) - np.sum(a) * np.sum(b)
                assert got == num / (n_cells * np.sum(a * a) - np.sum(a) ** 2), (t, tw)
                assert t != tw or got == 1.0
            words = None if t == steps else words_of(seed, s, step=t, n=n_band, zone=zone)
            band_sum, off_sum, hamming, jump = dyn.step(words)
            band = dyn.prev  # the band's positions: rows, or (row, step) of each bond
            if words is not None:
                for cells in dyn.refreshed:  # the band's cells and the zone's
                    last[cells] = t
                    count[cells] += 1
            if t in WAITING:
                stored[t] = band
            for i, tw in enumerate(WAITING):  # q(t_w, t): positions where B_t = B_{t_w}
                got = res.values["band_overlap"][s, t, i]
                if t < tw:
                    assert np.isnan(got)
                else:
                    same = sum(a == b for a, b in zip(band, stored[tw], strict=True))
                    assert got == same / len(band), (t, tw)
            assert res.values["band_density"][s, t] == (2 * band_sum + n_band) / (scale * n_band)
            assert res.values["band_energy_excess"][s, t] == 0.0  # T = 0: the ground state
            free = (2 * band_sum + n_band) / (scale * length)  # T = 0: its energy per column
            assert res.values["free_energy"][s, t] == free
            assert res.values["mean_density"][s, t] == (2 * off_sum + n_off) / (scale * n_off)
            if t == 0:
                assert np.isnan(res.values["hamming_distance"][s, t])
                assert np.isnan(res.values["band_jump"][s, t])
                assert np.isnan(res.values["jump_rate"][s, t])
            else:
                assert res.values["hamming_distance"][s, t] == hamming
                assert res.values["band_jump"][s, t] == jump
                positions = length - 1 if disorder == "bond" else length
                assert res.values["jump_rate"][s, t] == float(hamming > positions / 2)
            if t == 16:  # the snapshot at 17 is the field after 17 refreshes
                snap = res.snapshots[s, 1]
                np.testing.assert_array_equal(
                    level_of(snap[lat.valid_mask()], bits), dyn.m[lat.valid_mask()]
                )
        np.testing.assert_array_equal(
            res.final_levels[s][lat.valid_mask()], dyn.m[lat.valid_mask()]
        )
        np.testing.assert_array_equal(
            level_of(res.snapshots[s, 0][lat.valid_mask()], bits), m0[lat.valid_mask()]
        )
        assert np.all(np.isnan(res.snapshots[s, 0][~lat.valid_mask()]))


SHAPE = {"lattice": "square", "disorder": "site", "length": 12, "width": 7}
RUN = {"samples": 8, "steps": 150, "seed": 3}
RECORD = {"final": True, "snapshot_steps": (40,)}
EXECUTION = ("batch_size", "chunk")


def run(**kw):
    """A small ensemble: the keywords of the model, the Record, the Execution and the run
    sorted into the objects (the defaults above where not given)."""
    record = {
        **RECORD,
        **{k: kw.pop(k) for k in list(kw) if k in jaxshear.Record.__dataclass_fields__},
    }
    execution = {k: kw.pop(k) for k in list(kw) if k in EXECUTION}
    runs = {
        **RUN,
        **{
            k: kw.pop(k)
            for k in list(kw)
            if k in (*RUN, "initial_field", "first_sample", "execution")
        },
    }
    if execution:
        runs["execution"] = jaxshear.Execution(**execution)
    shape = {**SHAPE, **kw}
    model = jaxshear.model(shape.pop("lattice"), shape.pop("disorder"), **shape)
    return jaxshear.simulate(model, record=jaxshear.Record(**record), **runs)


@pytest.mark.parametrize(
    ("lattice", "disorder"),
    [("square", "site"), pytest.param("tilted", "bond", marks=pytest.mark.extended)],
)
def test_identical_for_any_batch_size_and_chunk_length(lattice, disorder):
    kw = {"lattice": lattice, "disorder": disorder, "width": 8}
    ref_run = run(**kw)
    for batch, chunk in [(1, 256), (3, 7), (8, 64)]:
        assert_same_simulation(
            ref_run, run(execution=jaxshear.Execution(batch_size=batch, chunk=chunk), **kw)
        )


def test_vmapped_ensemble_equals_a_loop_over_samples():
    whole = run()
    for i in range(whole.samples.size):
        one = run(samples=1, first_sample=i)
        for name in whole.values:
            np.testing.assert_array_equal(one.values[name][0], whole.values[name][i])
            np.testing.assert_array_equal(one.window[name][0], whole.window[name][i])
        np.testing.assert_array_equal(one.final_levels[0], whole.final_levels[i])


def test_window_averages_are_means_of_every_step():
    fine = run(linear_until=150, samples=3)
    coarse = run(samples=3, points_per_decade=4, linear_until=3)
    for name in fine.values:
        per_step = fine.values[name]
        for g, t in enumerate(coarse.t):
            prev = coarse.t[g - 1] if g else -1
            expect = per_step[:, prev + 1 : t + 1].mean(axis=1)
            np.testing.assert_allclose(coarse.window[name][:, g], expect, rtol=1e-14)
            np.testing.assert_array_equal(coarse.values[name][:, g], per_step[:, t])


def test_float_modes_follow_exact_on_the_same_stream():
    a = run(arithmetic="exact", bits=32)
    b = run(arithmetic="float64")
    assert b.info["bits"] == 32
    assert a.info["path_dtype"] == "int64"
    assert_same_simulation(a, b)
    c = run(arithmetic="float32", bits=12)
    d = run(arithmetic="exact", bits=12)
    # Sums of 12 sites of 12-bit values are exact in float32: same bands.
    assert_same_simulation(c, d)


def test_new_seed_or_length_does_not_recompile():
    compiles = []

    def listener(name, *_, **__):
        if name == "/jax/core/compile/backend_compile_duration":
            compiles.append(name)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        run(seed=10, steps=90)
        compiles.clear()
        run(seed=11, steps=333, snapshot_steps=[5, 200])
        assert compiles == []
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)


def test_zero_steps_is_the_ground_state_of_the_initial_field():
    res = run(steps=0, snapshot_steps=[0], samples=2)
    np.testing.assert_array_equal(res.t, [0])
    for s in range(2):
        field = res.snapshots[s, 0]
        band = jaxshear.find_band(field, "square", "site")
        assert res.values["band_density"][s, 0] == band.energy / 12


def test_given_initial_field():
    rng_np = np.random.default_rng(0)
    field = rng_np.random((12, 7))
    res = run(initial_field=field, steps=0, samples=2, snapshot_steps=[0])
    bits = res.info["bits"]
    expect = (2 * np.floor(field * 2**bits) + 1) / 2 ** (bits + 1)
    np.testing.assert_array_equal(res.snapshots[:, 0], np.broadcast_to(expect, (2, 12, 7)))
    band = jaxshear.find_band(expect, "square", "site")
    assert res.values["band_density"][0, 0] == band.energy / 12
    with pytest.raises(ValueError, match=r"initial_field must be finite and in \[0, 1\)"):
        run(initial_field=field + 1)
    with pytest.raises(ValueError, match=r"initial_field must have shape \(12, 7\)"):
        run(initial_field=field[:, :5])


def test_exact_mode_is_monotone_and_running_totals_are_exact():
    steps = 10_000
    res = jaxshear.simulate(
        jaxshear.model("square", "site", 16, observables=["mean_density"]),
        samples=2,
        steps=steps,
        seed=1,
        record=jaxshear.Record(linear_until=steps, final=True),
        execution=jaxshear.Execution(chunk=1000),
    )
    rho = res.values["mean_density"]
    assert rho.shape == (2, steps + 1)
    assert np.all(np.diff(rho, axis=1) >= 0)
    assert np.any(np.diff(rho, axis=1) > 0)
    np.testing.assert_array_equal(res.final_total, res.final_levels.sum(axis=(1, 2)))


@pytest.mark.parametrize(("lattice", "disorder"), some_variants(("tilted", "site")))
def test_running_totals_equal_from_scratch_on_every_variant(lattice, disorder):
    res = jaxshear.simulate(
        jaxshear.model(lattice, disorder, length=10, width=8),
        samples=3,
        steps=500,
        seed=9,
        record=jaxshear.Record(final=True),
    )
    valid = Lattice(lattice, disorder, 10, 8).valid_mask()
    totals = np.where(valid, res.final_levels, 0).reshape(3, -1).sum(axis=1)
    np.testing.assert_array_equal(res.final_total, totals)
    assert np.all(res.final_levels[:, ~valid] == -1)
    assert np.all(np.diff(res.values["mean_density"], axis=1) >= 0)


def test_paper_early_time_claims():
    """PRL 84, 3851: d ~ N for t < t_c1 ~ N; the first band's density is much below 0.5."""
    n = 64
    res = jaxshear.simulate(jaxshear.model("square", "site", n), samples=16, steps=n // 10, seed=2)
    d_over_n = res.mean("hamming_distance")[1:] / n
    assert np.all(d_over_n > 0.95), d_over_n
    assert res.mean("band_density")[0] < 0.25
    assert np.all(res.values["band_density"][:, 0] < 0.25)


@pytest.mark.parametrize(
    ("kw", "error", "match"),
    [
        ({"samples": 0}, ValueError, r"samples must be >= 1, got 0"),
        ({"samples": 2.5}, TypeError, r"samples must be an integer, got 2.5"),
        ({"steps": -1}, ValueError, r"steps must be >= 0, got -1"),
        ({"seed": -3}, ValueError, r"seed must be >= 0, got -3"),
        ({"width": 2}, ValueError, r"width \(W\) must be >= 3 on the square lattice, got 2"),
        ({"lattice": "tilted", "width": 7}, ValueError, r"width \(W\) must be even"),
        ({"arithmetic": "float16"}, ValueError, r"arithmetic must be one of"),
        (
            {"arithmetic": "float32", "bits": 24},
            ValueError,
            r"bits must be between 1 and 23 in float32 mode, got 24",
        ),
        ({"bits": 0}, ValueError, r"bits must be between 1 and 32 in exact mode, got 0"),
        ({"observables": ["density"]}, ValueError, r"unknown observable 'density'"),
        ({"snapshot_steps": [151]}, ValueError, r"snapshot_steps must lie in \[0, steps=150\]"),
        ({"batch_size": 0}, ValueError, r"batch_size must be >= 1, got 0"),
        ({"chunk": 0}, ValueError, r"chunk must be >= 1, got 0"),
    ],
)
def test_bad_arguments_are_refused_before_compiling(kw, error, match):
    with pytest.raises(error, match=match):
        run(**kw)


def test_overflow_of_the_running_total_is_refused_right_at_the_boundary():
    # n_cells * (2**32 - 1) must fit int64: 2**31 cells is the largest lattice at 32 bits
    arith = Arithmetic("exact", 32)
    Model(Lattice("square", "site", 2**16, 2**15), arith)  # 2**31 cells: accepted
    with pytest.raises(ValueError, match=r"could overflow the int64 running total.*bits <= 31"):
        Model(Lattice("square", "site", 2**16 + 1, 2**15), arith)
    with pytest.raises(ValueError, match=r"could overflow the int64 running total"):
        jaxshear.simulate(jaxshear.model("square", "site", length=2**16, width=2**15 + 1, bits=32))


@pytest.mark.parametrize("length", [8, 9])
def test_path_sums_switch_to_int64_without_wrapping(length):
    # at 28 bits int32 path sums hold 8 sites of the largest level, not 9
    bits = 28
    res = jaxshear.simulate(
        jaxshear.model("square", "site", length=length, width=3, bits=bits),
        initial_field=np.full((length, 3), 1 - 2.0 ** (-30)),
    )
    assert res.info["path_dtype"] == ("int32" if length == 8 else "int64")
    assert res.values["band_density"][0, 0] == 1 - 2.0 ** -(bits + 1)
    assert res.values["mean_density"][0, 0] == 1 - 2.0 ** -(bits + 1)


@pytest.mark.parametrize(("lattice", "disorder"), some_variants(("square", "bond")))
def test_batched_ensemble_equals_the_per_sample_step(lattice, disorder):
    """dynamics.step is the per-sample definition; the ensemble batches it (with the
    refresh scatter written at batch level): both must give the same trajectory."""
    from jaxshear import dynamics
    from jaxshear.dynamics import Model

    steps, seed = 40, 6
    lat = Lattice(lattice, disorder, 9, 8)
    model = Model(lat, Arithmetic("exact", 20))
    res = jaxshear.simulate(
        jaxshear.model(lattice, disorder, length=9, width=8),
        samples=3,
        steps=steps,
        seed=seed,
        record=jaxshear.Record(linear_until=steps, final=True),
    )
    with jax.enable_x64(True):
        for s in range(3):
            key = rng.sample_key(jnp.int64(seed), s)
            state = dynamics.initial_state(model, jnp.int64(seed), s)

            def body(t, carry, key=key):
                st, acc = carry
                st, rec = dynamics.step(model, st, key, jnp.int64(t))
                return st, acc.at[t].set(rec["band_sum"])

            state, band_sums = jax.jit(
                lambda st: jax.lax.fori_loop(0, steps, body, (st, jnp.zeros(steps, jnp.int64)))
            )(state)
            levels = lat.to_public(np.asarray(state.field), fill=-1)
            np.testing.assert_array_equal(levels, res.final_levels[s])
            expect = (2 * np.asarray(band_sums) + lat.band_cells) / (2.0**21 * lat.band_cells)
            np.testing.assert_array_equal(expect, res.values["band_density"][s, :steps])
