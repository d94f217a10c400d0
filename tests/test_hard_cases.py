"""Hard cases stay numerically stable: ties, extremes, overflow boundaries, float modes,
long runs, and bad user input."""

from fractions import Fraction

import numpy as np
import pytest
import reference as ref
from conftest import VARIANTS

import jaxshear
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics.observables import defined_on


# --- ties -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("lattice", "disorder"),
    [VARIANTS[0], *(pytest.param(*v, marks=pytest.mark.extended) for v in VARIANTS[1:])],
)
@pytest.mark.parametrize("levels", [1, 2, 3, 4])
def test_tie_heavy_fields_give_the_documented_band_in_every_mode(lattice, disorder, levels):
    """Constant (1 level), two-level and few-level fields: the band is the minimal path of
    the tie rule (brute force), the same in exact, float32 and float64 arithmetic and for
    every batch size; rows in range, observables finite."""
    rng = np.random.default_rng(levels)
    length, width = 7, 6
    lat = Lattice(lattice, disorder, length, width)
    fields = rng.integers(0, levels, size=(3, *lat.public_shape)) / 4 + 1 / 8  # < 1
    for f in fields:
        rows, ks, _ = ref.brute_force_band(f, lattice, disorder)
        band = jaxshear.find_band(f, lattice, disorder)
        np.testing.assert_array_equal(band.rows, rows)
        np.testing.assert_array_equal(band.step_index, ks)
        assert np.all((band.rows >= 0) & (band.rows < width))
    runs = []
    # every observable (the two-time ones too) on one variant; the paper's three on the
    # others (each variant's first compilation costs about twice as much with all twelve)
    every = (lattice, disorder) == VARIANTS[0]
    observables = jaxshear.DEFAULT_OBSERVABLES
    if every:
        observables = defined_on(lat)
    aging = {"waiting_times": (0, 10)} if every else {}
    for mode, batch in [("exact", None), ("float32", None), ("float64", None), ("exact", 1)]:
        model = jaxshear.model(
            lattice, disorder, length=length, width=width, arithmetic=mode, bits=12,
            observables=observables, **aging,
        )  # fmt: skip
        res = jaxshear.simulate(
            model,
            samples=3,
            steps=40,
            seed=5,
            initial_field=fields,
            record=jaxshear.Record(linear_until=40),
            execution=jaxshear.Execution(batch_size=batch),
        )
        for name in jaxshear.DEFAULT_OBSERVABLES:
            assert np.isfinite(res.values[name][:, 1:]).all()
        runs.append(res)
    for res in runs[1:]:
        for name in res.values:
            np.testing.assert_array_equal(res.values[name], runs[0].values[name], err_msg=name)


def test_a_constant_field_has_the_smallest_end_row_and_the_first_steps():
    """All paths tie: the band ends in row 0 and takes step index 0 back from there."""
    band = jaxshear.find_band(np.full((9, 5), 0.3), "square", "site")
    np.testing.assert_array_equal(band.step_index, 0)
    assert band.rows[-1] == 0
    np.testing.assert_array_equal(band.rows, (8 - np.arange(9)) % 5)  # steps -1 back from 0


# --- extremes ---------------------------------------------------------------------------
def test_densities_at_zero_and_at_the_top_of_the_range():
    top = 1 - 2.0**-53
    for lattice, disorder in VARIANTS:
        lat = Lattice(lattice, disorder, 8, 6)
        f = np.full(lat.public_shape, top)
        f[2] = 0.0
        band = jaxshear.find_band(f, lattice, disorder)
        rows, _, e = ref.brute_force_band(f, lattice, disorder)
        np.testing.assert_array_equal(band.rows, rows)
        assert band.energy == e
    bits = 20
    field = np.full((8, 5), 1 - 2.0**-30)
    field[:, 3] = 0.0
    res = jaxshear.simulate(
        jaxshear.model("square", "site", length=8, width=5, bits=bits), steps=0, initial_field=field
    )
    assert res.values["band_density"][0, 0] == 2.0 ** -(bits + 1)  # the lowest level
    assert res.values["mean_density"][0, 0] == 1 - 2.0 ** -(bits + 1)  # the highest


@pytest.mark.parametrize(("lattice", "disorder"), VARIANTS)
def test_the_smallest_lattice_runs_and_one_below_is_refused(lattice, disorder):
    width = jaxshear.MIN_WIDTH[lattice]
    res = jaxshear.simulate(
        jaxshear.model(lattice, disorder, length=2, width=width), samples=2, steps=30
    )
    assert np.isfinite(res.values["mean_density"]).all()
    with pytest.raises(ValueError, match=r"length \(L\) must be >= 2, got 1"):
        jaxshear.simulate(jaxshear.model(lattice, disorder, length=1, width=width))
    with pytest.raises(ValueError, match=rf"width \(W\) must be >= {width}"):
        jaxshear.simulate(jaxshear.model(lattice, disorder, length=2, width=width - 2))
    with pytest.raises(jaxshear.SceneError, match=rf"must be >= {max(width, 3)}"):
        jaxshear.Scene(lattice=lattice, disorder=disorder, sizes=(max(width, 3) - 1,), steps=1)


@pytest.mark.parametrize(("length", "width"), [(3, 4096), (4096, 3)])
def test_very_wide_and_very_long_lattices(length, width):
    rng = np.random.default_rng(0)
    f = rng.random((length, width))
    rows, _, e = ref.sweep_band(f, "square", "site")
    band = jaxshear.find_band(f, "square", "site")
    np.testing.assert_array_equal(band.rows, rows)
    assert band.energy == e
    res = jaxshear.simulate(
        jaxshear.model("square", "site", length=length, width=width),
        samples=2,
        steps=20,
        record=jaxshear.Record(final=True),
    )
    assert np.all(np.diff(res.values["mean_density"], axis=1) >= 0)
    np.testing.assert_array_equal(res.final_total, res.final_levels.reshape(2, -1).sum(1))


# --- overflow boundaries ------------------------------------------------------------------
def test_scene_overflow_is_refused_right_at_the_boundary():
    # n_cells * (2**bits - 1) <= 2**63 - 1: at 31 bits, 2**32 + 1 cells fit, not 2**32 + 2
    ok = jaxshear.Scene(sizes=(65536,), steps=1, bits=31)  # 2**32 cells: accepted
    assert ok.bits == 31
    with pytest.raises(
        jaxshear.SceneError,
        match=r"could overflow the int64 running total.*"
        r"use bits <= 31",
    ):
        jaxshear.Scene(sizes=(65536,), steps=1, bits=32)


# --- float modes -----------------------------------------------------------------------------
def test_float32_at_large_length_against_exact_on_identical_inputs():
    """Values with 20 bits are exact in float32; only float32 path sums round. The float32
    band is then minimal within the rounding of its sums (L * 2**-24 * energy), and most
    bands agree with exact arithmetic (the rate is documented in the README)."""
    rng = np.random.default_rng(7)
    length, width, bits = 4096, 24, 20
    agree = 0
    for _ in range(6):
        m = rng.integers(0, 2**bits, size=(length, width))
        values = (2 * m + 1) / 2.0 ** (bits + 1)
        exact = jaxshear.find_band(m, "square", "site")  # integer sums in int64
        f32 = jaxshear.find_band(values.astype(np.float32), "square", "site")
        e32_exact = int(m[np.arange(length), f32.rows].sum())  # its energy, exactly
        bound = length * 2.0**-24 * (f32.energy * 2.0 ** (bits + 1))
        assert 0 <= e32_exact - exact.energy <= bound
        agree += np.array_equal(f32.rows, exact.rows)
    assert agree >= 1


def test_one_minus_rho_keeps_its_relative_accuracy_near_one():
    """<rho> is formed from exact integer sums and rounded once, so 1 - <rho> is accurate
    to float64 rounding even when <rho> is 1 - 1e-9."""
    bits, length, width = 30, 16, 16
    levels = np.full((length, width), 2**bits - 1, dtype=np.int64)
    levels[:, 0] = 0  # the band's column
    levels[5, 7] = 2**bits - 40  # a few cells just below the top
    field = (2 * levels + 1) / 2.0 ** (bits + 1)
    res = jaxshear.simulate(
        jaxshear.model("square", "site", length=length, width=width, bits=bits),
        steps=0,
        initial_field=field,
    )
    off = levels[:, 1:].sum()
    n = length * (width - 1)
    exact = 1 - Fraction(2 * int(off) + n, 2 ** (bits + 1) * n)
    got = 1 - res.values["mean_density"][0, 0]
    assert abs(got - float(exact)) / float(exact) < 1e-6
    assert float(exact) < 1e-8


@pytest.mark.slow
def test_no_drift_of_running_sums_over_a_million_steps():
    steps = 1_000_000
    res = jaxshear.simulate(
        jaxshear.model("square", "site", length=4, width=3, observables=["mean_density"]),
        samples=2,
        steps=steps,
        record=jaxshear.Record(final=True, linear_until=0, points_per_decade=2),
        execution=jaxshear.Execution(chunk=4096),
    )
    np.testing.assert_array_equal(res.final_total, res.final_levels.reshape(2, -1).sum(1))
    lv = res.final_levels.reshape(2, -1)
    rows = [jaxshear.find_band(lv[s].reshape(4, 3), "square", "site") for s in range(2)]
    for s in range(2):
        band = int(lv[s].reshape(4, 3)[np.arange(4), rows[s].rows].sum())
        n = 12 - 4
        exact = Fraction(2 * (int(lv[s].sum()) - band) + n, 2**21 * n)
        assert res.values["mean_density"][s, -1] == float(exact)


# --- long runs ----------------------------------------------------------------------------
@pytest.mark.slow
def test_exact_mode_over_a_hundred_thousand_steps():
    steps = 100_000
    res = jaxshear.simulate(
        jaxshear.model("tilted", "bond", length=8, width=6, observables=["mean_density"]),
        samples=2,
        steps=steps,
        record=jaxshear.Record(final=True, linear_until=steps),
        execution=jaxshear.Execution(chunk=4096),
    )
    rho = res.values["mean_density"]
    assert rho.shape == (2, steps + 1)
    assert np.all(np.diff(rho, axis=1) >= 0)
    valid = Lattice("tilted", "bond", 8, 6).valid_mask()
    totals = np.where(valid, res.final_levels, 0).reshape(2, -1).sum(1)
    np.testing.assert_array_equal(res.final_total, totals)


# --- bad user input -------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, -0.25, 1.0, 7.0])
def test_bad_initial_fields_are_refused(bad):
    field = np.full((6, 5), 0.5)
    field[2, 3] = bad
    with pytest.raises(ValueError, match=r"initial_field must be finite and in \[0, 1\)"):
        jaxshear.simulate(jaxshear.model("square", "site", length=6, width=5), initial_field=field)


def test_bad_distribution_names_are_refused():
    with pytest.raises(jaxshear.SceneError, match=r"refresh.family must be one of"):
        jaxshear.Scene.from_toml_string('steps = 1\n[refresh]\nfamily = "normal"\n')
