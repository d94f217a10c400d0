"""The diamond hierarchical lattice (PRL 84, 3851: "the same model on a hierarchical
lattice"): exact recursion over generations, backtrack, and the incremental update of the
band's blocks only (O(b N) per step). The lattice, its bond array, the recursion and its
tie rule: docs/model.md ("Hierarchical (diamond) lattice").

The block pyramid of one sample is one flat array of the block costs E_k of levels
k = 0..n-1 one after another (level k at offset :func:`offsets`\\ [k]), each level in
block order: the children of block m of level k are the s b consecutive blocks
m s b + sigma b + beta of level k + 1 (segment sigma, branch beta), so that a block's
children are one contiguous window and the band's blocks of neighbouring levels are
neighbours in memory. Level n is the bond field itself, in its (s**n, b**n) layout. The
branch a block chooses is not stored: it is the first minimum over the branch sums of its
children's window, which the band reads on its way down anyway (a block's children
change only when it is on the band, and then it is recomputed). Cost per step and its
growth with n: docs/hierarchical-cost.md.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear.core.cells import write as write_cells
from jaxshear.core.ties import draw_index, first_minimum


class Pyramid(NamedTuple):
    """Block costs E_k of levels k = 0..n-1 of one sample (E_n is the bond field), flat,
    in block order (module docstring)."""

    costs: jax.Array  # (P,) in the field's dtype, P = sum_{k<n} (b s)**k


class Blocks(NamedTuple):
    """The band's blocks, read off a pyramid and its bond field (:func:`band_blocks`).

    index[k]: (s**k,) block-order index within level k of the band's block at segment
    position X (k = 0..n-1); choice[k]: its branch (int32); windows[k]: (s**k, s, b) the
    costs of its children (k = 0..n-2); tiles: (s**(n-1), s, b) the bonds under its
    level n-1 blocks (their children); rows: (s**n,) the rows y(x) of its bonds; energy:
    the level-0 cost, the band's.
    """

    index: tuple
    choice: tuple
    windows: tuple
    tiles: jax.Array
    rows: jax.Array
    energy: jax.Array


def offsets(n: int, s: int, b: int) -> tuple[int, ...]:
    """Offset of every level k = 0..n in the flat pyramid (the last one: its size)."""
    return tuple(int(v) for v in np.cumsum([0] + [(s * b) ** k for k in range(n)]))


def to_block_order(level: jax.Array, k: int, s: int, b: int) -> jax.Array:
    """Level k of shape (s**k, b**k) (rows X, columns Y) as a flat array in block order:
    the digits of X and Y interleaved, coarsest first."""
    if k == 0:
        return level.reshape(1)
    digits = level.reshape((s,) * k + (b,) * k)
    order = [d for j in range(k) for d in (j, k + j)]
    return digits.transpose(order).reshape(-1)


def from_block_order(flat: jax.Array, k: int, s: int, b: int) -> jax.Array:
    """The inverse of :func:`to_block_order`: shape (s**k, b**k)."""
    if k == 0:
        return flat.reshape(1, 1)
    digits = flat.reshape((s, b) * k)
    order = [2 * j for j in range(k)] + [2 * j + 1 for j in range(k)]
    return digits.transpose(order).reshape(s**k, b**k)


def _best(windows: jax.Array, b: int):
    """Cost and branch (ties: the smallest) of blocks given the costs of their children,
    shape (..., s, b): the branch sums over the segments, in the field's dtype (int32
    while the whole path's sum fits, see jaxshear.core.arithmetic), and their first minimum."""
    sums = windows.sum(axis=-2, dtype=windows.dtype)
    return first_minimum(sums[..., beta] for beta in range(b))


def _free(windows: jax.Array, temperature) -> jax.Array:
    """The free energy of blocks given the free energies of their children, shape
    (..., s, b): -T log sum_beta exp(-(sum over the segments of branch beta) / T), the
    log-sum-exp shifted by the smallest branch sum (no exponential overflows)."""
    sums = windows.sum(axis=-2)
    m = jnp.min(sums, axis=-1)
    t = jnp.asarray(temperature, sums.dtype)
    return m - t * jnp.log(jnp.sum(jnp.exp(-(sums - m[..., None]) / t), axis=-1))


def full_recursion(bonds: jax.Array, n: int, s: int, b: int, temperature=None) -> Pyramid:
    """Every block's cost, bottom-up (a static loop over the n levels): level n - 1 from
    the bond array, the coarser ones from the windows of their children. With a
    ``temperature`` T > 0 (float bonds): every block's free energy (:func:`_free`)."""

    def reduce(w):
        return _best(w, b)[0] if temperature is None else _free(w, temperature)

    xs, yb = bonds.shape
    tiles = bonds.reshape(xs // s, s, yb // b, b).transpose(0, 2, 1, 3)
    costs = [None] * n
    costs[n - 1] = to_block_order(reduce(tiles), n - 1, s, b)
    for k in range(n - 2, -1, -1):
        costs[k] = reduce(costs[k + 1].reshape((s * b) ** k, s, b))
    return Pyramid(costs=jnp.concatenate(costs))


def _windows(array: jax.Array, starts, size):
    """The windows array[start : start + size] (one gather): shape (len(starts), *size)."""
    return jax.vmap(lambda *st: jax.lax.dynamic_slice(array, st, size))(*starts)


def _bond_windows(bonds: jax.Array, rows: jax.Array, s: int, b: int):
    """The (s, b) tiles of bonds under the band's level n - 1 blocks (``rows``: their
    rows on the coarse grid of the bond array)."""
    x = jnp.arange(rows.shape[0], dtype=jnp.int32) * s
    return _windows(bonds, (x, rows * b), (s, b))


def _choose(sums: jax.Array, *labels: jax.Array) -> tuple[jax.Array, ...]:
    """The labels of the first minimum over the last axis of ``sums`` (ties: the smallest
    first label; the first labels increase along the axis), as one reduce. XLA:CPU does
    not fuse a reduce into its consumers, so each level's band index is computed once.
    Built from elementwise operations instead, the index of level k is an expression of
    the choices of all the levels above it, which XLA fused into (recomputed for) every
    element of every gather that reads it: O(n) work per element (seen in the compiled
    step)."""
    dtype = sums.dtype
    top = jnp.finfo(dtype).max if jnp.issubdtype(dtype, jnp.floating) else jnp.iinfo(dtype).max

    def pick(a, c):
        take = (c[0] < a[0]) | ((c[0] == a[0]) & (c[1] < a[1]))
        return tuple(jnp.where(take, y, x) for x, y in zip(a, c, strict=True))

    label_top = jnp.asarray(jnp.iinfo(jnp.int32).max, jnp.int32)
    inits = (jnp.asarray(top, dtype), *(label_top for _ in labels))
    return jax.lax.reduce((sums, *labels), inits, pick, (sums.ndim - 1,))[1:]


def band_blocks(pyr: Pyramid, bonds: jax.Array, n: int, s: int, b: int, draw=None) -> Blocks:
    """The band's blocks at every level and the rows of its bonds: from the single level-0
    block down, each level's branches from the windows of their children (one gather of
    s**k windows at level k; the bond tiles at level n - 1).

    Every read of the costs here leads to the values written back after the refresh
    (:func:`changes`, :func:`jaxshear.core.cells.write`), so that XLA can order the reads
    before the write and update the costs in place. A read that does not, such as a
    record of the energy sliced straight from the array (XLA fuses the slice into the
    record), makes it copy the whole pyramid every step (measured: about 2x slower at
    n = 9, 5x at n = 11); so the energy is read by the gather of level 1 (n > 2).

    ``draw``: None (the minimal band), or draw(k, window) -> the branch (int32, (s**k,))
    of each band block of level k given the window of its children (the Gibbs band:
    :func:`gibbs_draw`); ``energy`` is then the level-0 block's free energy."""
    off, sb = offsets(n, s, b), s * b
    energy = pyr.costs[0]  # replaced by a read in the gather of level 1 when n > 2
    branch = jnp.arange(b, dtype=jnp.int32)
    index, choice, windows = [jnp.zeros(1, jnp.int32)], [], []
    rows = jnp.zeros(1, jnp.int32)
    for k in range(n):
        if k == n - 1:
            window = _bond_windows(bonds, rows, s, b)
        elif k == 0:
            window = pyr.costs[off[1] : off[1] + sb].reshape(1, s, b)
        elif k == 1:  # one more window, at 0: its first entry is the energy
            starts = jnp.concatenate([jnp.zeros(1, jnp.int32), off[2] + index[1] * sb])
            window = _windows(pyr.costs, (starts,), (sb,))
            energy, window = window[0, 0], window[1:].reshape(s, s, b)
        else:
            window = _windows(pyr.costs, (off[k + 1] + index[k] * sb,), (sb,))
            window = window.reshape(s**k, s, b)
        if draw is None:
            sums = window.sum(axis=-2, dtype=window.dtype)
            below, below_rows = _choose(
                sums, index[k][:, None] * sb + branch, rows[:, None] * b + branch
            )
        else:
            pick = draw(k, window)
            below, below_rows = index[k] * sb + pick, rows * b + pick
        choice.append(below_rows % b)
        rows = jnp.repeat(below_rows, s)
        windows.append(window)
        if k < n - 1:
            index.append(jnp.repeat(below, s) + jnp.tile(jnp.arange(s, dtype=jnp.int32) * b, s**k))
    return Blocks(
        index=tuple(index),
        choice=tuple(choice),
        windows=tuple(windows[:-1]),
        tiles=windows[-1],
        rows=rows,
        energy=energy,
    )


def band_rows(pyr: Pyramid, bonds: jax.Array, n: int, s: int, b: int) -> jax.Array:
    """The rows y(x) of the band's bonds, shape (s**n,)."""
    return band_blocks(pyr, bonds, n, s, b).rows


def energy(pyr: Pyramid) -> jax.Array:
    return pyr.costs[0]


def changes(blocks: Blocks, new: jax.Array, n: int, s: int, b: int):
    """The new costs of the band's blocks when its bonds take the values ``new`` (shape
    (s**n,), in the field's dtype; ``blocks`` from :func:`band_blocks` of the pyramid
    and field before): (where, values), their positions in the flat pyramid and their
    costs, levels n - 1 down to 0.

    Every block sums the window of its children read on the way down (the bond tiles at
    level n - 1), where its band children (branch ``blocks.choice[k]``, every segment)
    take their new values: the new bonds, then the costs just computed one level below.
    Nothing is read from the pyramid or the field here."""
    off = offsets(n, s, b)
    branch = jnp.arange(b, dtype=jnp.int32)
    cost, costs = new, []
    for k in range(n - 1, -1, -1):
        window = blocks.tiles if k == n - 1 else blocks.windows[k]
        on_band = branch == blocks.choice[k][:, None, None]
        window = jnp.where(on_band, cost.reshape(s**k, s, 1).astype(window.dtype), window)
        cost = _best(window, b)[0]
        costs.append(cost)
    where = jnp.concatenate([off[k] + blocks.index[k] for k in range(n - 1, -1, -1)])
    return where, jnp.concatenate(costs)


def update(pyr: Pyramid, blocks: Blocks, new: jax.Array, n: int, s: int, b: int) -> Pyramid:
    """The pyramid after the band's bonds took the values ``new`` (:func:`changes`): exact,
    equal to :func:`full_recursion` of the new field."""
    where, values = changes(blocks, new, n, s, b)
    return Pyramid(costs=write_cells(pyr.costs, (where,), values))  # as the engine writes


# --- the Gibbs band (T > 0) --------------------------------------------------------------
def block_count(n: int, s: int) -> int:
    """The band's blocks over the levels 0..n-1 (one branch drawn for each): sum s**k."""
    return sum(s**k for k in range(n))


def gibbs_draw(uniforms: jax.Array, temperature, n: int, s: int, cost=None):
    """The ``draw`` of :func:`band_blocks` for the Gibbs band: each band block of level k
    takes branch beta with probability proportional to exp(-(sum over its segments of
    the children's free energies) / T), by the inverse distribution function of its own
    uniform (``uniforms``: :func:`block_count` of them, level 0 first, blocks in order).
    ``cost`` turns the stored bonds of the level n - 1 tiles into costs."""
    starts = np.cumsum([0] + [s**k for k in range(n)])

    def draw(k, window):
        if k == n - 1 and cost is not None:
            window = cost(window)
        sums = window.sum(axis=-2)
        t = jnp.asarray(temperature, sums.dtype)
        u = uniforms[starts[k] : starts[k + 1]]
        return jax.vmap(draw_index)(-sums / t, u)

    return draw


def band_cells(blocks: Blocks, s: int, b: int) -> jax.Array:
    """The band's bonds (stored numbers), (s**n,), in the order of its rows: the tiles'
    entries of the chosen branches."""
    tiles = blocks.tiles
    branch = jnp.repeat(blocks.choice[-1], s).reshape(*tiles.shape[:2], 1)
    return jnp.take_along_axis(tiles, branch, axis=2).reshape(-1)
