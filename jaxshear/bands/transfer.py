"""The min-plus transfer matrix: forward sweep (a lax.scan over columns whose output is
the int8 predecessor choice of every site) and backtrack (a reverse lax.scan) of one
sample, fixed ends, and :func:`find_band`. The recursion and the tie rule: docs/model.md;
how find_band sums and its integer bounds: docs/arithmetic.md.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxshear.core.lattice import (
    Lattice,
    end_order,
)
from jaxshear.core.ties import CHOICE_DTYPE, first_minimum


class Band(NamedTuple):
    """A band in internal coordinates.

    j: (L,) int32 compact site of the band in every column.
    k: (L - 1,) int8 index of the step from column x to x + 1 (entry x).
    energy: scalar, the band's summed cost in the dtype of the costs.
    cells: (L,) sites or (L - 1,) bonds, the band's entries of the cost field (from
    :func:`backtrack` with ``cost``), else None.
    log_z: the Gibbs band's (T > 0) log Z of the field, from the forward scan that drew
    it (densities and T in density units), else None.
    """

    j: jax.Array
    k: jax.Array
    energy: jax.Array
    cells: jax.Array | None = None  # the band's cells in the cost field, when asked for
    log_z: jax.Array | None = None  # log Z of the field (the Gibbs band, T > 0), else None


def _relax(ext: jax.Array, bond: jax.Array | None, offsets: tuple[int, ...]):
    """min_k over predecessors, smallest k on ties. Returns (best, choice).

    ext: the front with one ghost cell on each side, ext[i + 1] = front[i % Wc], so that
    the candidates of every site through step k are the contiguous slice
    ext[1 + o_k : 1 + o_k + Wc] (no concatenate per candidate: see the speed notes).
    """
    wc = ext.shape[0] - 2

    def candidates():
        for k, o in enumerate(offsets):
            cand = ext[1 + o : 1 + o + wc]  # cand[j] = front[(j + o) % Wc]
            yield cand if bond is None else cand + bond[k]

    return first_minimum(candidates())


def _ghost(front: jax.Array) -> jax.Array:
    return jnp.concatenate([front[-1:], front, front[:1]])


def forward(
    lat: Lattice, cost: jax.Array, start: int | None = None, inf=None
) -> tuple[jax.Array, jax.Array]:
    """Forward min-plus sweep of one sample.

    cost: internal-layout field, (L, Wc) for sites or (L - 1, S, Wc) for bonds.
    start: None (free start) or the compact site the band must start from in column 0;
    the other sites then start at ``inf``, a sentinel larger than any path sum (its
    headroom is reserved in the path dtype, see :class:`jaxshear.dynamics.Model`).
    Returns (front, choices): the cost front of the last column, shape (Wc,), and the
    predecessor choices, shape (L, Wc) for sites (row 0 unused) or (L - 1, Wc) for bonds
    (row x: choices of column x + 1). The carry is the front with ghost cells.
    """
    offsets = lat.offsets
    wc = cost.shape[-1]
    ext0 = jnp.zeros(wc + 2, cost.dtype)
    if start is not None:
        inf = jnp.asarray(jnp.inf if inf is None else inf, cost.dtype)
        first = jnp.where(jnp.arange(wc) == start, jnp.zeros((), cost.dtype), inf)
    if lat.is_bond:

        def body(ext, bond):
            best, choice = _relax(ext, bond, offsets)
            return _ghost(best), choice

        if start is not None:
            ext0 = _ghost(first)
        ext, choices = jax.lax.scan(body, ext0, cost)
        return ext[1:-1], choices

    def body(ext, site):
        best, choice = _relax(ext, None, offsets)
        return _ghost(best + site), choice

    if start is None:
        ext, choices = jax.lax.scan(body, ext0, cost)
        return ext[1:-1], choices
    # fixed start: column 0 holds the start site alone (this slices, i.e. copies, the
    # field: a cost paid by fixed-start models only)
    ext, choices = jax.lax.scan(body, _ghost(first + cost[0]), cost[1:])
    return ext[1:-1], jnp.concatenate([jnp.zeros((1, wc), CHOICE_DTYPE), choices])


def backtrack(
    lat: Lattice,
    front: jax.Array,
    choices: jax.Array,
    end: int | None = None,
    cost: jax.Array | None = None,
) -> Band:
    """Reverse scan over the choices from the end site: the given compact site ``end``, or
    the one of minimal energy (tie rule above). With ``cost`` (the swept field), the band's
    cells are read on the way (``Band.cells``): in the loop that already visits them, so
    that no gather of the field runs beside the refresh that overwrites it in place."""
    offsets = jnp.asarray(lat.offsets, jnp.int32)
    wc = lat.compact_width
    if end is None:
        order = jnp.asarray(end_order(lat))
        end = order[jnp.argmin(front[order])]  # argmin takes the first, i.e. smallest row
    else:
        end = jnp.asarray(end)

    def body(j, xs):
        choice, column = xs
        k = choice[j]
        if column is None:
            cell = None
        elif lat.is_bond:  # bond row x: the bonds into column x + 1 (j is its site)
            cell = column[k, j]
        else:
            cell = column[j]
        return (j + offsets[k]) % wc, (j, k, cell)

    xs = (choices, cost)
    first, (js, ks, cells) = jax.lax.scan(body, end.astype(jnp.int32), xs, reverse=True)
    if lat.is_bond:
        js = jnp.concatenate([first[None], js])
    else:
        ks = ks[1:]
    return Band(j=js, k=ks, energy=front[end], cells=cells)


def solve(
    lat: Lattice,
    cost: jax.Array,
    start: int | None = None,
    end: int | None = None,
    inf=None,
    cells: bool = False,
) -> Band:
    """Band of one internal-layout cost field (free ends unless given, see forward);
    ``cells``: with the band's entries of ``cost`` (see :func:`backtrack`)."""
    front, choices = forward(lat, cost, start, inf)
    return backtrack(lat, front, choices, end, cost if cells else None)


def compact_site(lat: Lattice, x: int, row: int) -> int:
    """Compact index j of the site (x, row)."""
    return lat.compact_site(x, row)


# The one rule for a fixed start: the other sites of column 0 start at a sentinel above
# every path sum, so that no band starts there. In floating point it is +inf. With integer
# cells in [lo, hi] (lo <= 0 <= hi) every number a sweep forms is a partial sum of one
# path's n cells, in [n lo, n hi]; the sentinel n (hi - lo) + 1 keeps every path from an
# excluded site above them all, and the largest number formed is n (2 hi - lo) + 1.
def start_sentinel(n: int, lo: int, hi: int, integer: bool = True) -> int | None:
    """The starting cost of the sites a fixed start excludes (None: +inf, for floats)."""
    if not integer:
        return None
    lo, hi = min(int(lo), 0), max(int(hi), 0)
    return n * (hi - lo) + 1


def largest_sum(n: int, lo: int, hi: int, fixed_start: bool) -> int:
    """The largest |number| a sweep over integer cells in [lo, hi] forms (n cells a band)."""
    lo, hi = min(int(lo), 0), max(int(hi), 0)
    if fixed_start:
        return start_sentinel(n, lo, hi) + n * hi
    return n * max(hi, -lo)


# Integer fields of find_band are summed in int64: n * max|value| < 2**63 with a free start
# (every partial path sum fits), and < 2**61 with a fixed start (then the largest number
# formed, at most 3 n max|value| + 1, fits too).
INT_BOUND_FREE = 2**63
INT_BOUND_FIXED_START = 2**61
