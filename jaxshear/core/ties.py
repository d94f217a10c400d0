"""The tie rule of every minimisation in jaxshear: the smallest index wins. The sweep's
predecessor choice (:mod:`jaxshear.bands.transfer`) and the hierarchical recursion's branch
choice (:mod:`jaxshear.bands.hierarchical`) both use :func:`first_minimum`; the whole tie rule
of a band: docs/model.md ("Tie rule"). At T > 0 a choice is drawn instead, by the inverse
distribution function of one uniform (:func:`draw_index`: the Gibbs band of
:mod:`jaxshear.bands.thermal` and of the hierarchical lattice)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

CHOICE_DTYPE = jnp.int8  # the index of the chosen candidate (steps, branches: a few)


def first_minimum(candidates) -> tuple[jax.Array, jax.Array]:
    """Elementwise minimum of ``candidates`` (arrays of one shape, in index order; any
    iterable, so that each can be formed as it is needed) and the index of the first
    candidate that attains it (int8): ties go to the smallest index. Costs are finite, so
    floats skip the NaN handling of a float minimum."""
    best = choice = None
    for k, cand in enumerate(candidates):
        if best is None:
            best, choice = cand, jnp.zeros(cand.shape, CHOICE_DTYPE)
            continue
        better = cand < best
        choice = jnp.where(better, jnp.asarray(k, CHOICE_DTYPE), choice)
        if jnp.issubdtype(cand.dtype, jnp.integer):
            best = jnp.minimum(best, cand)  # one instruction on CPU
        else:
            best = jnp.where(better, cand, best)
    return best, choice


def draw_index(weights_log: jax.Array, u) -> jax.Array:
    """Index drawn with probability proportional to exp(weights_log) (entries -inf have
    probability 0): the first index whose cumulative weight exceeds u times the total
    (inverse CDF; u in (0, 1))."""
    m = jnp.max(weights_log)
    w = jnp.exp(weights_log - m)  # the largest is 1: no overflow, no all-zero sum
    c = jnp.cumsum(w)
    i = jnp.sum(c <= u * c[-1])  # number of cumulative weights at or below the threshold
    # rounding could put the threshold at the total: take the last index of positive weight
    last = w.shape[0] - 1 - jnp.argmax(w[::-1] > 0)
    return jnp.minimum(i, last).astype(jnp.int32)
