"""The band's walls (wall_density) and the joint counts of wall density and jumps
(wall_jumps) against the plain NumPy dynamics of tests/reference.py, step by step and
exactly, on the square and tilted lattices; the lattices they are not defined on are
refused in one line."""

import numpy as np
import pytest
import reference as ref
from test_dynamics import words_of

import jaxshear
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics.observables.walls import WALL_BINS, WALL_OFFSETS

BITS = 20


def walls(m, rows, lattice):
    """(offsets, sides) level sums of the wall cells of the band ``rows`` (public rows)
    in the field ``m`` (public layout): k compact sites away, k rows on the square
    lattice, 2k on the tilted one; the weaker side last."""
    d = 2 if lattice == "tilted" else 1
    width = m.shape[1]
    x = np.arange(m.shape[0])
    out = []
    for k in WALL_OFFSETS:
        plus = int(m[x, (np.asarray(rows) + d * k) % width].sum())
        minus = int(m[x, (np.asarray(rows) - d * k) % width].sum())
        out.append([plus, minus, min(plus, minus)])
    return np.array(out, dtype=object)


def density(sums, length):
    return np.array([[(2 * s + length) / (2 ** (BITS + 1) * length) for s in r] for r in sums])


def bin_of(sums, length):
    """floor(density * bins), in integers, clipped."""
    f = np.vectorize(
        lambda s: min(
            max((2 * s + length) * WALL_BINS // (2 ** (BITS + 1) * length), 0), WALL_BINS - 1
        )
    )
    return f(sums).astype(int)


@pytest.mark.parametrize(
    ("lattice", "width"),
    [("square", 8), pytest.param("tilted", 14, marks=pytest.mark.extended)],  # tilted: 4 s
)
def test_walls_and_their_jump_counts_match_the_numpy_dynamics(lattice, width):
    length, seed, steps = 9, 3, 80
    lat = Lattice(lattice, "site", length, width)
    model = jaxshear.model(
        lattice,
        "site",
        length=length,
        width=width,
        observables=["jump_rate", "wall_density", "wall_jumps"],
    )
    res = jaxshear.simulate(
        model, samples=2, steps=steps, seed=seed, record=jaxshear.Record(linear_until=steps)
    )
    assert np.array_equal(res.t, np.arange(steps + 1))
    assert res.values["wall_density"].shape == (2, steps + 1, 3, 3)
    assert res.values["wall_jumps"].shape == (2, steps + 1, 2, 3, 3, WALL_BINS, 2)
    seen_jumps = 0
    for s in range(2):
        m0 = np.asarray(words_of(seed, s, shape=lat.public_shape)) >> (32 - BITS)
        dyn = ref.Dynamics(m0, lattice, "site", BITS)
        counts = np.zeros((2, 3, 3, WALL_BINS, 2), np.int64)
        prev_rows = None
        for t in range(steps + 1):
            np.testing.assert_array_equal(res.values["wall_jumps"][s, t], counts, err_msg=str(t))
            field = dyn.m.copy()  # the field B_t is found in
            words = None if t == steps else words_of(seed, s, step=t, n=lat.band_cells)
            _, _, hamming, _ = dyn.step(words)
            rows = dyn.prev_rows
            now = walls(field, rows, lattice)
            np.testing.assert_array_equal(res.values["wall_density"][s, t], density(now, length))
            if t == 0:
                prev_rows = rows
                continue
            jump = int(2 * hamming > length)
            assert res.values["jump_rate"][s, t] == jump
            seen_jumps += jump
            for i, sums in enumerate((walls(field, prev_rows, lattice), now)):
                b = bin_of(sums, length)
                for o in range(3):
                    for side in range(3):
                        counts[i, o, side, b[o, side], jump] += 1
            prev_rows = rows
    assert seen_jumps > 0  # both kinds of step were counted
    # every step from 1 on in every offset and side, once
    assert res.values["wall_jumps"][0, steps].sum() == (steps - 1) * 2 * 3 * 3


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"lattice": "square", "disorder": "bond", "length": 9, "width": 8}, "site disorder only"),
        ({"lattice": "square", "length": 9, "width": 6}, "at least 7 sites per column"),
        ({"lattice": "tilted", "length": 9, "width": 12}, "at least 7 sites per column"),
        (
            {"lattice": "hierarchical", "disorder": "bond", "size": 8},
            "not defined on the hierarchical",
        ),
    ],
)
def test_walls_are_refused_where_they_are_not_defined(kw, match):
    for name in ("wall_density", "wall_jumps"):
        with pytest.raises(ValueError, match=match) as e:
            jaxshear.model(observables=[name], **kw)
        assert "\n" not in str(e.value)
