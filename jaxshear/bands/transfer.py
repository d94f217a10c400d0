"""The min-plus transfer matrix: forward sweep (a lax.scan over columns whose output is
the int8 predecessor choice of every site) and backtrack (a reverse lax.scan) of one
sample, fixed ends, and :func:`find_band`. The recursion and the tie rule: docs/model.md;
how find_band sums and its integer bounds: docs/arithmetic.md.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear.core.lattice import (
    DISORDERS,
    LATTICES,
    MIN_LENGTH,
    MIN_WIDTH,
    Lattice,
    check_ends,
    end_order,
)
from jaxshear.core.lattice import STEPS as STEPS_OF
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


class PublicBand(NamedTuple):
    """The band of a public-layout field (see :func:`find_band`)."""

    rows: np.ndarray  # (L,) row y of the band in each column
    steps: np.ndarray  # (L - 1,) y-increment from column x to x + 1 (-1, 0 or +1)
    step_index: np.ndarray  # (L - 1,) index of that step in lattice.STEPS
    energy: float | int  # summed density along the band (L sites or L - 1 bonds)
    unwrapped: np.ndarray  # (L,) rows[0] + the cumulative steps: not reduced mod W


def _solve_any(lat: Lattice, cost: jax.Array, start=None, end=None, inf=None) -> Band:
    if lat.is_hierarchical:
        from jaxshear.bands import hierarchical

        n, seg, br = lat.generations, lat.segments, lat.branches
        pyr = hierarchical.full_recursion(cost, n, seg, br)
        rows = hierarchical.band_rows(pyr, cost, n, seg, br)
        return Band(
            j=rows, k=jnp.zeros(lat.length - 1, CHOICE_DTYPE), energy=hierarchical.energy(pyr)
        )
    return solve(lat, cost, start, end, inf)


_solve_any_jit = jax.jit(_solve_any, static_argnums=(0, 2, 3))


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _shape_rule(lattice: str, disorder: str, branches, segments) -> str:
    """The shapes find_band accepts, in words (the smallest lattices of lattice.py)."""
    if lattice == "hierarchical":
        return f"(s**n, b**n) = ({segments}**n, {branches}**n) with n >= 1"
    width = f"W >= {MIN_WIDTH[lattice]}" + (" even" if lattice == "tilted" else "")
    sizes = f"L >= {MIN_LENGTH}, {width}"
    if disorder == "bond":
        return f"(L - 1, W, {len(STEPS_OF[lattice])}) with {sizes}"
    return f"(L, W) with {sizes}"


def _lattice_of_field(arr: np.ndarray, lattice, disorder, branches, segments) -> Lattice:
    """The Lattice of a public-layout field, or one line naming its shape and the rule."""
    hier = lattice == "hierarchical"
    n_axes = 3 if (disorder == "bond" and not hier) else 2
    rule = _shape_rule(lattice, disorder, branches, segments)
    what = f"{disorder} disorder on the {lattice} lattice"
    if arr.ndim != n_axes:
        raise ValueError(
            f"density must have {n_axes} axes for {what}, shape {rule}; "
            f"got shape {_short(arr.shape)}"
        )
    if n_axes == 3:
        length, width, n_s = arr.shape[0] + 1, arr.shape[1], arr.shape[2]
        if n_s != len(STEPS_OF[lattice]):
            raise ValueError(
                f"density must have {len(STEPS_OF[lattice])} bonds per site on the {lattice} "
                f"lattice (last axis), shape {rule}; got {n_s} (shape {_short(arr.shape)})"
            )
    else:
        length, width = arr.shape
    try:
        return Lattice(lattice, disorder, length, width, branches, segments)
    except ValueError as err:
        shape_error = err
    # Raises the error if it is not about the shape (branches, segments): the smallest
    # lattice of this kind is valid whenever they are.
    if hier:
        Lattice(lattice, disorder, segments, branches, branches, segments)
    else:
        Lattice(lattice, disorder, MIN_LENGTH, MIN_WIDTH[lattice])
    raise ValueError(
        f"density: shape {_short(arr.shape)} does not fit {what}, which needs shape "
        f"{rule}: {shape_error}"
    ) from None


def _check_integer_sums(lat: Lattice, internal: np.ndarray, fixed_start: bool) -> None:
    """Refuse integer cells whose path sums could leave int64 (see INT_SENTINEL)."""
    top = max(int(internal.max()), -int(internal.min()))  # exact: Python integers
    n = lat.band_cells
    if lat.is_hierarchical:
        cells = f"n = N = {n} bonds on a band"
    elif lat.is_bond:
        cells = f"n = L - 1 = {n} bonds on a band"
    else:
        cells = f"n = L = {n} sites on a band"
    if fixed_start:
        if n * top < INT_BOUND_FIXED_START:
            return
        rule = "with a fixed start (start_row) must satisfy n * max|value| < 2**61"
    else:
        if n * top < INT_BOUND_FREE:
            return
        rule = "must satisfy n * max|value| < 2**63 (every path sum in int64)"
    raise ValueError(
        f"density: integer entries {rule} ({cells}); here max|value| = {top}, "
        f"n * max|value| = {n * top}"
    )


def _check_reachable(lat: Lattice, start_row: int, end_row: int) -> None:
    """A band of L - 1 steps of at most one row moves at most L - 1 rows (periodic in W)."""
    apart = min((end_row - start_row) % lat.width, (start_row - end_row) % lat.width)
    if apart > lat.length - 1:
        raise ValueError(
            f"end_row must be reachable from start_row {start_row} in L - 1 = "
            f"{lat.length - 1} steps (at most L - 1 rows apart, periodic in W = "
            f"{lat.width}), got {end_row} ({apart} rows apart)"
        )


def find_band(
    density,
    lattice: str = "square",
    disorder: str = "site",
    *,
    branches: int = 2,
    segments: int = 2,
    objective: str = "min",
    start_row: int | None = None,
    end_row: int | None = None,
) -> PublicBand:
    """The shear band of one density field: the minimal directed path spanning x.

    Parameters
    ----------
    density : array_like
        Public layout (see :mod:`jaxshear.core.lattice`): shape (L, W) for site disorder,
        (L - 1, W, S) for bond disorder; (s**n, b**n) bond costs on the hierarchical
        lattice (:mod:`jaxshear.bands.hierarchical`), with the smallest sizes of
        :data:`jaxshear.core.lattice.MIN_WIDTH`. Any finite real values; on the tilted
        lattice the cells that are not part of the lattice are ignored. Integer entries
        (signed or unsigned) must satisfy n * max|value| < 2**63, with n the cells of a
        band (L sites, L - 1 bonds, N on the hierarchical lattice), and n * max|value|
        < 2**61 with a fixed start; larger ones are refused.
    lattice : "square", "tilted" or "hierarchical"
    disorder : "site" or "bond" (the hierarchical lattice has bonds only)
    branches, segments : b and s of the hierarchical lattice.
    objective : "min" (default) or "max": the path of maximal summed density.
    start_row, end_row : fixed ends (point-to-line: start_row; point-to-point: both, at
        most L - 1 rows apart, periodic in W).

    Returns
    -------
    PublicBand with ``rows`` (L,), ``steps`` and ``step_index`` (L - 1,) and ``energy``.
    Sums are computed in the input's own floating dtype (float32 or float64, no
    quantization); integer inputs are summed exactly in int64 (within the bound above).
    Ties are broken by the rule in :mod:`jaxshear.bands.transfer` (on the hierarchical lattice:
    the smallest branch in every block, coarse blocks first). On the hierarchical lattice
    ``steps`` are the row differences and ``step_index`` is zero (a band is given by its
    rows there).
    """
    if lattice not in LATTICES:
        raise ValueError(f"lattice must be one of {LATTICES}, got {_short(lattice)}")
    if disorder not in DISORDERS:
        raise ValueError(f"disorder must be one of {DISORDERS}, got {_short(disorder)}")
    arr = np.asarray(density)
    hier = lattice == "hierarchical"
    if np.issubdtype(arr.dtype, np.bool_) or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise TypeError(
            f"density must hold real numbers (float32, float64 or integers of at most "
            f"64 bits), got dtype {arr.dtype}"
        )
    if not np.issubdtype(arr.dtype, np.integer) and arr.dtype not in (np.float32, np.float64):
        raise TypeError(f"density must be float32, float64 or integer, got dtype {arr.dtype}")
    lat = _lattice_of_field(arr, lattice, disorder, branches, segments)
    if objective not in ("min", "max"):
        raise ValueError(f"objective must be 'min' or 'max', got {_short(objective)}")

    check_ends(lat, start_row, end_row)
    if end_row is not None:
        _check_reachable(lat, start_row, end_row)
    internal = lat.to_internal(arr)
    if np.issubdtype(internal.dtype, np.integer):
        _check_integer_sums(lat, internal, start_row is not None)
        internal = internal.astype(np.int64)  # exact: every entry is below 2**63
    elif not np.all(np.isfinite(internal)):
        raise ValueError("density must be finite on every cell of the lattice")
    start = None if start_row is None else lat.compact_site(0, start_row)
    end = None if end_row is None else lat.compact_site(lat.length - 1, end_row)
    cost = -internal if objective == "max" else internal
    inf = None
    if start is not None:
        integer = np.issubdtype(cost.dtype, np.integer)
        lo, hi = (int(cost.min()), int(cost.max())) if integer else (0, 0)
        inf = start_sentinel(lat.band_cells, lo, hi, integer)
    with jax.enable_x64(True):
        band = _solve_any_jit(lat, jnp.asarray(cost), start, end, inf)
        j, k, energy = (np.asarray(a) for a in (band.j, band.k, band.energy))
    x = np.arange(lat.length)
    k = k.astype(np.int64)
    rows = np.asarray(lat.rows(x, j.astype(np.int64)))
    steps = np.diff(rows) if hier else np.asarray(lat.steps)[k]
    energy = (-energy if objective == "max" else energy)[()].item()
    return PublicBand(
        rows=rows,
        steps=steps,
        step_index=k,
        energy=energy,
        unwrapped=rows[0] + np.concatenate([[0], np.cumsum(steps)]),
    )
