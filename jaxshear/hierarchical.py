"""The diamond hierarchical lattice (PRL 84, 3851: "the same model on a hierarchical
lattice"): exact recursion over generations, backtrack, and the incremental update of the
band's blocks only (O(b N) per step). The lattice, its bond array, the recursion and its
tie rule: docs/model.md ("Hierarchical (diamond) lattice").
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxshear.ties import first_minimum


class Pyramid(NamedTuple):
    """Block costs E_k (k = 0..n-1; E_n is the bond field) and choices C_k, one sample."""

    costs: tuple  # E_k, shape (s**k, b**k)
    choices: tuple  # C_k, shape (s**k, b**k), int8


def _reduce(child: jax.Array, s: int, b: int):
    """E_k and C_k from E_{k+1} of shape (s**(k+1), b**(k+1))."""
    xs, yb = child.shape
    blocks = child.reshape(xs // s, s, yb // b, b)
    # (s**k, b**k, b): every branch of every block, summed in the field's dtype (int32
    # while the whole path's sum fits, see jaxshear.arithmetic)
    sums = blocks.sum(axis=1, dtype=child.dtype)
    return first_minimum(sums[..., beta] for beta in range(b))


def full_recursion(bonds: jax.Array, n: int, s: int, b: int) -> Pyramid:
    """Every block's cost and choice, bottom-up (a static loop over the n levels)."""
    costs, choices = [None] * n, [None] * n
    level = bonds
    for k in range(n - 1, -1, -1):
        level, choice = _reduce(level, s, b)
        costs[k], choices[k] = level, choice
    return Pyramid(costs=tuple(costs), choices=tuple(choices))


def band_rows(pyr: Pyramid, n: int, s: int, b: int) -> tuple[jax.Array, ...]:
    """The band's block rows Y_k (shape (s**k,)) at every level k = 0..n; Y_n are the
    rows y(x) of its bonds."""
    rows = [jnp.zeros(1, jnp.int32)]
    for k in range(n):
        beta = pyr.choices[k][jnp.arange(s**k), rows[k]].astype(jnp.int32)
        rows.append(jnp.repeat(rows[k] * b + beta, s))
    return tuple(rows)


def energy(pyr: Pyramid) -> jax.Array:
    return pyr.costs[0][0, 0]


def update(pyr: Pyramid, bonds: jax.Array, rows, n: int, s: int, b: int) -> Pyramid:
    """Recompute the band's blocks after its bonds changed (``bonds`` is the new field,
    ``rows`` the band's block rows from :func:`band_rows`): exact, equal to
    :func:`full_recursion` of the new field."""
    costs, choices = list(pyr.costs), list(pyr.choices)
    child = bonds
    for k in range(n - 1, -1, -1):
        xk = jnp.arange(s**k)
        yk = rows[k]
        x_child = xk[:, None, None] * s + jnp.arange(s)[None, :, None]  # (s**k, s, 1)
        y_child = yk[:, None, None] * b + jnp.arange(b)[None, None, :]  # (s**k, 1, b)
        sums = child[x_child, y_child].sum(axis=1, dtype=child.dtype)  # (s**k, b)
        best, choice = first_minimum(sums[:, beta] for beta in range(b))
        costs[k] = costs[k].at[xk, yk].set(best, unique_indices=True)
        choices[k] = choices[k].at[xk, yk].set(choice, unique_indices=True)
        child = costs[k]
    return Pyramid(costs=tuple(costs), choices=tuple(choices))
