"""The band of a field: brute force, the NumPy sweep, and properties that need no reference."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from conftest import VARIANTS, field_shape, seed_of, some_variants

import jaxshear
from jaxshear.bands import transfer
from jaxshear.core.lattice import Lattice

# tiny sizes per lattice, the smallest allowed included
TINY = {
    "square": [(2, 3), (3, 4), (5, 3), (4, 5), (6, 4)],
    "tilted": [(2, 4), (3, 4), (5, 6), (6, 4), (7, 8)],
}


def fields(rng, shape, kind, n):
    for _ in range(n):
        if kind == "continuous":
            yield rng.random(shape)
        elif kind == "binary":
            yield rng.integers(0, 2, size=shape).astype(np.float64)
        elif kind == "three-level":
            yield rng.integers(0, 3, size=shape).astype(np.float64) / 2
        elif kind == "constant":
            yield np.full(shape, 0.25)


def assert_same_band(band, rows, ks, energy):
    np.testing.assert_array_equal(band.rows, rows)
    np.testing.assert_array_equal(band.step_index, ks)
    assert band.energy == energy


@pytest.mark.parametrize(("lattice", "disorder"), VARIANTS)
@pytest.mark.parametrize("kind", ["continuous", "binary", "three-level", "constant"])
def test_band_is_brute_force_minimum_with_tie_rule(lattice, disorder, kind):
    rng = np.random.default_rng(seed_of(lattice, disorder, kind))
    for length, width in TINY[lattice]:
        shape = field_shape(lattice, disorder, length, width)
        for field in fields(rng, shape, kind, 6 if kind != "constant" else 1):
            rows, ks, energy = ref.brute_force_band(field, lattice, disorder)
            assert_same_band(jaxshear.find_band(field, lattice, disorder), rows, ks, energy)


@pytest.mark.parametrize(("lattice", "disorder"), VARIANTS)
def test_band_equals_numpy_sweep_on_larger_fields(lattice, disorder):
    rng = np.random.default_rng(7)
    for length, width in [(40, 24), (17, 30)]:
        shape = field_shape(lattice, disorder, length, width)
        for field in [rng.random(shape), rng.integers(0, 4, size=shape).astype(np.float64)]:
            rows, ks, energy = ref.sweep_band(field, lattice, disorder)
            assert_same_band(jaxshear.find_band(field, lattice, disorder), rows, ks, energy)


@pytest.mark.parametrize(("lattice", "disorder"), VARIANTS)
def test_band_is_legal_path_and_energy_is_its_sum_and_the_forward_minimum(lattice, disorder):
    rng = np.random.default_rng(3)
    length, width = 23, 12
    field = rng.random(field_shape(lattice, disorder, length, width))
    band = jaxshear.find_band(field, lattice, disorder)
    steps = np.asarray(jaxshear.STEPS[lattice])
    assert band.rows.shape == (length,)
    assert band.steps.shape == (length - 1,)
    assert np.all((band.rows >= 0) & (band.rows < width))
    np.testing.assert_array_equal(band.steps, steps[band.step_index])
    np.testing.assert_array_equal((band.rows[:-1] + band.steps) % width, band.rows[1:])
    if lattice == "tilted":
        assert np.all((np.arange(length) + band.rows) % 2 == 0)
    assert band.energy == ref.path_energy(field, lattice, disorder, band.rows, band.step_index)
    lat = Lattice(lattice, disorder, length, width)
    with jax.enable_x64(True):
        front, _ = transfer.forward(lat, jnp.asarray(lat.to_internal(field)))
    assert band.energy == float(np.min(np.asarray(front)))


@pytest.mark.parametrize(("lattice", "disorder"), some_variants(("square", "site")))
def test_backtrack_reads_the_band_cells_of_the_field(lattice, disorder):
    """Band.cells (read in the backtrack, for the float modes' band levels) are the
    field's entries at the band's cells, and they sum to its energy."""
    from jaxshear.dynamics import band_index

    rng = np.random.default_rng(5)
    for length, width in [(2, 4), (9, 6), (16, 12)]:
        lat = Lattice(lattice, disorder, length, width)
        for field in (rng.random(field_shape(lattice, disorder, length, width)), None):
            if field is None:  # ties everywhere
                field = rng.integers(0, 2, field_shape(lattice, disorder, length, width))
            cost = jnp.asarray(lat.to_internal(field).astype(np.float32))
            band = transfer.solve(lat, cost, cells=True)
            assert transfer.solve(lat, cost).cells is None
            expected = np.asarray(cost)[tuple(np.asarray(i) for i in band_index(lat, band))]
            assert band.cells.shape == (lat.band_cells,)
            np.testing.assert_array_equal(np.asarray(band.cells), expected)
            assert float(np.sum(np.asarray(band.cells, np.float64))) == pytest.approx(
                float(band.energy), rel=1e-6
            )


@pytest.mark.parametrize(("lattice", "disorder"), VARIANTS)
def test_adding_a_constant_leaves_the_band_unchanged(lattice, disorder):
    rng = np.random.default_rng(11)
    shape = field_shape(lattice, disorder, 19, 10)
    cells = 19 - 1 if disorder == "bond" else 19
    for levels in (8, 2**20):  # tie-heavy and continuous-like integer fields
        field = rng.integers(0, levels, size=shape)
        band = jaxshear.find_band(field, lattice, disorder)
        shifted = jaxshear.find_band(field + 12345, lattice, disorder)
        np.testing.assert_array_equal(band.rows, shifted.rows)
        np.testing.assert_array_equal(band.steps, shifted.steps)
        assert shifted.energy == band.energy + 12345 * cells


def test_sums_in_the_input_dtype():
    rng = np.random.default_rng(5)
    f32 = rng.random((30, 9)).astype(np.float32)
    band = jaxshear.find_band(f32, "square", "site")
    assert isinstance(band.energy, float)
    assert band.energy == ref.path_energy(f32, "square", "site", band.rows, band.step_index)
    rows, ks, energy = ref.sweep_band(f32, "square", "site")
    assert_same_band(band, rows, ks, energy)
    ints = rng.integers(-5, 5, size=(8, 5))
    band = jaxshear.find_band(ints, "square", "site")
    assert isinstance(band.energy, int)
    assert band.energy == ref.brute_force_band(ints, "square", "site")[2]


def test_negative_values_are_allowed():
    field = -np.random.default_rng(0).random((6, 4))
    rows, ks, energy = ref.brute_force_band(field, "square", "site")
    assert_same_band(jaxshear.find_band(field, "square", "site"), rows, ks, energy)


def test_tilted_ignores_cells_off_the_lattice():
    rng = np.random.default_rng(2)
    field = rng.random((9, 8))
    lat = Lattice("tilted", "site", 9, 8)
    spoiled = np.where(lat.valid_mask(), field, np.nan)
    a = jaxshear.find_band(field, "tilted", "site")
    b = jaxshear.find_band(spoiled, "tilted", "site")
    np.testing.assert_array_equal(a.rows, b.rows)
    assert a.energy == b.energy


@pytest.mark.parametrize(
    ("args", "error", "match"),
    [
        ((np.zeros((1, 5)), "square", "site"), ValueError, r"length \(L\) must be >= 2, got 1"),
        ((np.zeros((4, 2)), "square", "site"), ValueError, r"width \(W\) must be >= 3.*got 2"),
        ((np.zeros((4, 5)), "tilted", "site"), ValueError, r"width \(W\) must be even .*got 5"),
        ((np.zeros((4, 2)), "tilted", "site"), ValueError, r"width \(W\) must be >= 4 .*got 2"),
        ((np.zeros((4, 5)), "hexagonal", "site"), ValueError, r"lattice must be one of"),
        ((np.zeros((4, 5)), "square", "plaquette"), ValueError, r"disorder must be one of"),
        ((np.zeros((4, 5)), "square", "bond"), ValueError, r"must have 3 axes for bond"),
        ((np.zeros((4, 5, 2)), "square", "bond"), ValueError, r"3 bonds per site .*got 2"),
        ((np.full((4, 5), np.nan), "square", "site"), ValueError, r"must be finite"),
        ((np.full((4, 5), np.inf), "square", "site"), ValueError, r"must be finite"),
        ((np.zeros((4, 5), dtype=bool), "square", "site"), TypeError, r"real numbers.*bool"),
    ],
)
def test_bad_input_is_refused_with_a_clear_message(args, error, match):
    with pytest.raises(error, match=match):
        jaxshear.find_band(*args)
