"""The walls of the band (what makes it jump): the mean density of the cells beside the
band in each column, and the joint counts of the wall density and the jumps over every
step, in exact integers.

The wall at offset k of a band is, in each column x, the site k compact sites above
(side "plus") or below ("minus") the band's site j_x, periodic in y: k rows away on the
square lattice, 2k rows (the column's own sites) on the tilted one. Its density is the
mean over the columns; the weaker wall ("weaker") is the side of the lower one. Defined
for site disorder on the square and tilted lattices, with at least 2 * 3 + 1 sites per
column (so the walls and the band's site are distinct).
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxshear.dynamics.observables.base import Carry, Dim, Step
from jaxshear.dynamics.observables.records import _is_jump

WALL_OFFSETS = (1, 2, 3)  # compact sites from the band's site in its column
WALL_SIDES = ("plus", "minus", "weaker")
WALL_BINS = 32  # bin b holds the wall densities in [b / 32, (b + 1) / 32); the end bins
# also hold those below 0 or from 1 on (laws beyond [0, 1))
WALL_OF = ("previous_band", "band")  # the wall of B_(t-1) or of B_t, both in the field of t

OFFSET = Dim("offset", WALL_OFFSETS, "compact sites from the band's site in its column")
SIDE = Dim("side", WALL_SIDES, "plus or minus y, or the side of the lower mean density")


def check_walls(lattice) -> None:
    """Refuse, in one line naming the rule, a lattice on which the walls are not defined."""
    if lattice.is_hierarchical:
        raise ValueError(
            "observables: the band's walls (wall_density, wall_jumps) are not defined on the "
            "hierarchical lattice (its columns have no rows beside a bond)"
        )
    if lattice.is_bond:
        raise ValueError(
            "observables: the band's walls (wall_density, wall_jumps) are defined for site "
            "disorder only (a bond has no sites beside it in its column)"
        )
    need = 2 * max(WALL_OFFSETS) + 1
    if lattice.compact_width < need:
        raise ValueError(
            f"observables: the band's walls (wall_density, wall_jumps) need at least {need} "
            f"sites per column (offsets up to {max(WALL_OFFSETS)} on either side), got "
            f"{lattice.compact_width} (width {lattice.width})"
        )


def wall_sums(model, field, j):
    """(offsets, sides) int64: the level sums over the columns of the wall cells of the
    band with compact sites ``j`` in ``field`` (one sample, internal layout), the weaker
    side's last (the smaller sum: the same number of cells on either side)."""
    lat = model.lattice
    x = jnp.arange(lat.length)
    rows = []
    for k in WALL_OFFSETS:
        plus = jnp.sum(model.decode(field[x, (j + k) % lat.compact_width]), dtype=jnp.int64)
        minus = jnp.sum(model.decode(field[x, (j - k) % lat.compact_width]), dtype=jnp.int64)
        rows.append(jnp.stack([plus, minus, jnp.minimum(plus, minus)]))
    return jnp.stack(rows)


def wall_bin(model, sums):
    """The density bin of each wall's level sum, exact in integers: a level m stands for
    (m + c) / 2**k, so L cells of level sum S have the density (2 S + 2c L) /
    (2**(k + 1) L), in bin floor(density * WALL_BINS), clipped to 0..WALL_BINS - 1."""
    k, c2 = model.grid
    n = model.lattice.length
    num = (2 * sums + c2 * n) * WALL_BINS
    return jnp.clip(num // (2 ** (k + 1) * n), 0, WALL_BINS - 1)


def _wall_density(step: Step):
    return wall_sums(step.model, step.field, step.band.j)


def _counts_init(model, levels):
    shape = (len(WALL_OF), len(WALL_OFFSETS), len(WALL_SIDES), WALL_BINS, 2)
    return {"wall_counts": jnp.zeros(shape, jnp.int64)}


def _counts_update(step: Step):
    """Add this step to the joint counts: for the wall of B_(t-1) and of B_t (both in the
    field B_t is drawn from, before its refresh), each offset and side, the wall's density
    bin and whether B_t is a jump (``jump_rate``'s definition). t = 0 has no previous
    band and adds nothing."""
    model = step.model
    sums = jnp.stack(
        [
            wall_sums(model, step.field, step.carry["prev_j"]),
            wall_sums(model, step.field, step.band.j),
        ]
    )  # (wall of, offsets, sides)
    bins = wall_bin(model, sums)
    jump = _is_jump(step)
    hit = (bins[..., None] == jnp.arange(WALL_BINS))[..., None] & (jnp.arange(2) == jump)
    add = (hit & (step.t > 0)).astype(jnp.int64)
    return {"wall_counts": step.carry["wall_counts"] + add}


WALL_COUNTS = Carry("wall_counts", _counts_init, _counts_update)

COUNT_DIMS = (
    Dim("wall_of", WALL_OF, "the wall of the previous band B_(t-1) or of the band B_t"),
    OFFSET,
    SIDE,
    Dim(
        "wall_bin",
        tuple(b / WALL_BINS for b in range(WALL_BINS)),
        f"lower edge of the wall-density bin (width 1/{WALL_BINS})",
    ),
    Dim("jump", (0, 1), "1: the band B_t is a jump (as in jump_rate), 0: it is not"),
)
