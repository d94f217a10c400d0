"""The min-plus transfer matrix: forward sweep and backtrack of one sample.

The band is the ground state of a directed polymer (PRL 84, 3851: "the spanning
directed path along which sum rho_i is minimal", found with the transfer matrix).
With the internal layout of :mod:`jaxshear.lattice`, the cost front of column x is

    site disorder:  F_x(j) = rho(x, j) + min_k F_{x-1}(j + o_k),   F_{-1} = 0
    bond disorder:  F_{x+1}(j) = min_k [F_x(j + o_k) + b(x, k, j)],  F_0 = 0

The forward sweep is a ``lax.scan`` over columns whose carry is the front and whose
output is the predecessor choice k of every site (int8); the backtrack is a reverse
``lax.scan`` over those choices.

Tie rule (a total order on paths): among paths of minimal energy the band is the one
with the smallest end row y_{L-1}; among those, the one whose step indices read
backwards, (k_{L-1}, k_{L-2}, ..., k_1), are lexicographically smallest, where k_x is
the index in ``lattice.STEPS`` of the step from column x - 1 to x. The sweep realises
it by keeping, at every site, the smallest k among the minimal candidates.
Energies are summed from left to right in the dtype of the costs.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear.lattice import Lattice, end_order

CHOICE_DTYPE = jnp.int8


class Band(NamedTuple):
    """A band in internal coordinates.

    j: (L,) int32 compact site of the band in every column.
    k: (L - 1,) int8 index of the step from column x to x + 1 (entry x).
    energy: scalar, the band's summed cost in the dtype of the costs.
    """

    j: jax.Array
    k: jax.Array
    energy: jax.Array


def _relax(ext: jax.Array, bond: jax.Array | None, offsets: tuple[int, ...]):
    """min_k over predecessors, smallest k on ties. Returns (best, choice).

    ext: the front with one ghost cell on each side, ext[i + 1] = front[i % Wc], so that
    the candidates of every site through step k are the contiguous slice
    ext[1 + o_k : 1 + o_k + Wc] (no concatenate per candidate: see the speed notes).
    """
    wc = ext.shape[0] - 2
    best = choice = None
    for k, o in enumerate(offsets):
        cand = ext[1 + o : 1 + o + wc]  # cand[j] = front[(j + o) % Wc]
        if bond is not None:
            cand = cand + bond[k]
        if best is None:
            best, choice = cand, jnp.zeros(cand.shape, CHOICE_DTYPE)
        else:
            better = cand < best
            choice = jnp.where(better, jnp.asarray(k, CHOICE_DTYPE), choice)
            if jnp.issubdtype(cand.dtype, jnp.integer):
                best = jnp.minimum(best, cand)  # one instruction on CPU
            else:  # costs are finite: skip the NaN handling of a float minimum
                best = jnp.where(better, cand, best)
    return best, choice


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


def backtrack(lat: Lattice, front: jax.Array, choices: jax.Array, end: int | None = None) -> Band:
    """Reverse scan over the choices from the end site: the given compact site ``end``, or
    the one of minimal energy (tie rule above)."""
    offsets = jnp.asarray(lat.offsets, jnp.int32)
    wc = lat.compact_width
    if end is None:
        order = jnp.asarray(end_order(lat))
        end = order[jnp.argmin(front[order])]  # argmin takes the first, i.e. smallest row
    else:
        end = jnp.asarray(end)

    def body(j, choice):
        k = choice[j]
        return (j + offsets[k]) % wc, (j, k)

    first, (js, ks) = jax.lax.scan(body, end.astype(jnp.int32), choices, reverse=True)
    if lat.is_bond:
        js = jnp.concatenate([first[None], js])
    else:
        ks = ks[1:]
    return Band(j=js, k=ks, energy=front[end])


def solve(
    lat: Lattice, cost: jax.Array, start: int | None = None, end: int | None = None, inf=None
) -> Band:
    """Band of one internal-layout cost field (free ends unless given, see forward)."""
    front, choices = forward(lat, cost, start, inf)
    return backtrack(lat, front, choices, end)


def compact_site(lat: Lattice, x: int, row: int) -> int:
    """Compact index j of the site (x, row)."""
    return (x + row) // 2 % lat.compact_width if lat.kind == "tilted" else row


class PublicBand(NamedTuple):
    """The band of a public-layout field (see :func:`find_band`)."""

    rows: np.ndarray  # (L,) row y of the band in each column
    steps: np.ndarray  # (L - 1,) y-increment from column x to x + 1 (-1, 0 or +1)
    step_index: np.ndarray  # (L - 1,) index of that step in lattice.STEPS
    energy: float | int  # summed density along the band (L sites or L - 1 bonds)
    unwrapped: np.ndarray  # (L,) rows[0] + the cumulative steps: not reduced mod W


def _solve_any(lat: Lattice, cost: jax.Array, start=None, end=None) -> Band:
    if lat.is_hierarchical:
        from jaxshear import hierarchical

        n, seg, br = lat.generations, lat.segments, lat.branches
        pyr = hierarchical.full_recursion(cost, n, seg, br)
        rows = hierarchical.band_rows(pyr, n, seg, br)[-1]
        return Band(
            j=rows, k=jnp.zeros(lat.length - 1, CHOICE_DTYPE), energy=hierarchical.energy(pyr)
        )
    inf = 2**62 if jnp.issubdtype(cost.dtype, jnp.integer) else None  # sentinel, fixed start
    return solve(lat, cost, start, end, inf)


_solve_any_jit = jax.jit(_solve_any, static_argnums=(0, 2, 3))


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
        Public layout (see :mod:`jaxshear.lattice`): shape (L, W) for site disorder,
        (L - 1, W, S) for bond disorder; (s**n, b**n) bond costs on the hierarchical
        lattice (:mod:`jaxshear.hierarchical`). Any finite real values; on the tilted
        lattice the cells that are not part of the lattice are ignored.
    lattice : "square", "tilted" or "hierarchical"
    disorder : "site" or "bond" (the hierarchical lattice has bonds only)
    branches, segments : b and s of the hierarchical lattice.
    objective : "min" (default) or "max": the path of maximal summed density.
    start_row, end_row : fixed ends (point-to-line: start_row; point-to-point: both).
        Integer densities with a fixed start must keep |sums| below 2**61.

    Returns
    -------
    PublicBand with ``rows`` (L,), ``steps`` and ``step_index`` (L - 1,) and ``energy``.
    Sums are computed in the input's own floating dtype (float32 or float64, no
    quantization); integer inputs are summed exactly in int64. Ties are broken by the rule
    in :mod:`jaxshear.transfer` (on the hierarchical lattice: the smallest branch in every
    block, coarse blocks first). On the hierarchical lattice ``steps`` are the row
    differences and ``step_index`` is zero (a band is given by its rows there).
    """
    arr = np.asarray(density)
    hier = lattice == "hierarchical"
    n_axes = 3 if (disorder == "bond" and not hier) else 2
    if arr.ndim != n_axes:
        raise ValueError(
            f"density must have {n_axes} axes for {disorder} disorder "
            f"({'(L - 1, W, S)' if n_axes == 3 else '(L, W)'}), got shape {arr.shape}"
        )
    if np.issubdtype(arr.dtype, np.bool_) or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise TypeError(f"density must hold real numbers, got dtype {arr.dtype}")
    if n_axes == 3:
        length, width, n_s = arr.shape[0] + 1, arr.shape[1], arr.shape[2]
    else:
        (length, width), n_s = arr.shape, None
    lat = Lattice(lattice, disorder, length, width, branches, segments)
    if n_s is not None and n_s != lat.n_steps:
        raise ValueError(
            f"density must have {lat.n_steps} bonds per site on the {lattice} lattice "
            f"(last axis), got {n_s}"
        )
    if np.issubdtype(arr.dtype, np.integer):
        arr = arr.astype(np.int64)
    elif arr.dtype not in (np.float32, np.float64):
        raise TypeError(f"density must be float32, float64 or integer, got dtype {arr.dtype}")
    internal = lat.to_internal(arr)
    if not np.all(np.isfinite(internal)):
        raise ValueError("density must be finite on every cell of the lattice")
    if objective not in ("min", "max"):
        raise ValueError(f"objective must be 'min' or 'max', got {objective!r}")
    from jaxshear.dynamics import Model

    Model(lat, start_row=start_row, end_row=end_row)  # validates the end rows
    start = None if start_row is None else compact_site(lat, 0, start_row)
    end = None if end_row is None else compact_site(lat, lat.length - 1, end_row)
    cost = -internal if objective == "max" else internal
    with jax.enable_x64(True):
        band = _solve_any_jit(lat, jnp.asarray(cost), start, end)
        j, k, energy = (np.asarray(a) for a in band)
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
