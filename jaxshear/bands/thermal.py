"""The band at finite temperature T > 0: a path drawn from the Gibbs measure over the
spanning directed paths, P(path) proportional to exp(-E(path) / T).

The forward recursion of free energies is a ``lax.scan`` over the columns (a log-sum-exp
shifted by the smallest candidate, so that no exponential overflows); the backward
sampling a reverse ``lax.scan`` that draws each column's predecessor from the stored fronts,
one uniform per column. The same shape as :mod:`jaxshear.bands.transfer`'s min-plus sweep and
backtrack (T -> 0 turns the log-sum-exp into the min). Internal layout and step offsets as
there: the predecessor of compact site j of column x through step k is j + o_k (mod Wc)
of column x - 1.

Site disorder: F_0(j) = rho(0, j), F_x(j) = rho(x, j) - T log sum_k exp(-F_{x-1}(j + o_k) / T).
Bond disorder: F_0(j) = 0, F_{x+1}(j) = -T log sum_k exp(-(F_x(j + o_k) + b(x, k, j)) / T),
with b(x, k, j) the bond from (x, j + o_k) to (x + 1, j) (the internal bond layout).
A fixed start puts F_0 = +inf off the start site; those sites have zero weight and are
never drawn. log Z = log sum_j exp(-F_{L-1}(j) / T) for a free end, -F_{L-1}(end) / T for
a fixed one. The free energy of the field is -T log Z.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxshear.bands.transfer import Band
from jaxshear.core.lattice import Lattice
from jaxshear.core.ties import draw_index as _draw


def _lse_min(cands: jax.Array, temperature) -> jax.Array:
    """-T log sum_k exp(-c_k / T) over axis 0, shifted by the smallest c_k: every
    exponent is <= 0, so nothing overflows; +inf where every candidate is +inf (an
    unreachable site: weight 0). cands: (K, Wc)."""
    m = jnp.min(cands, axis=0)
    finite = jnp.isfinite(m)
    safe = jnp.where(finite, m, 0.0)
    s = jnp.sum(jnp.exp(-(cands - safe) / temperature), axis=0)  # >= 1 where finite
    return jnp.where(finite, safe - temperature * jnp.log(s), jnp.inf)


def _candidates(front: jax.Array, offsets: tuple[int, ...], bond=None) -> jax.Array:
    """(K, Wc): front[(j + o_k) % Wc] (+ the bond b(x, k, j))."""
    cands = jnp.stack([jnp.roll(front, -o) for o in offsets])
    return cands if bond is None else cands + bond


def free_energy_fronts(
    lat: Lattice, cost: jax.Array, temperature, start: int | None = None
) -> jax.Array:
    """F_x(j) for every column x (shape (L, Wc)), in the dtype of ``cost`` (a float dtype).

    cost: the internal-layout field, (L, Wc) for sites, (L - 1, K, Wc) for bonds. start:
    None (free start) or the compact site of column 0 the paths start from."""
    offsets = lat.offsets
    wc = lat.compact_width
    t = jnp.asarray(temperature, cost.dtype)
    zero = jnp.zeros(wc, cost.dtype)
    if start is None:
        first = cost[0] if not lat.is_bond else zero
    else:
        at = jnp.arange(wc) == start
        first = jnp.where(at, cost[0] if not lat.is_bond else zero, jnp.inf)

    if lat.is_bond:

        def body(front, bond):
            new = _lse_min(_candidates(front, offsets, bond), t)
            return new, new

        _, rest = jax.lax.scan(body, first, cost)
    else:

        def body(front, site):
            new = site + _lse_min(_candidates(front, offsets), t)
            return new, new

        _, rest = jax.lax.scan(body, first, cost[1:])
    return jnp.concatenate([first[None], rest])


def log_partition(fronts: jax.Array, temperature, end: int | None = None) -> jax.Array:
    """log Z from the fronts: over the last column's sites (free end) or at ``end``."""
    t = jnp.asarray(temperature, fronts.dtype)
    last = fronts[-1]
    if end is not None:
        return -last[end] / t
    return -_lse_min(last[:, None], t)[0] / t


def sample_band(
    lat: Lattice,
    cost: jax.Array,
    fronts: jax.Array,
    temperature,
    uniforms: jax.Array,
    end: int | None = None,
) -> Band:
    """One path drawn from the Gibbs measure given the fronts (reverse scan).

    uniforms: (L,) in (0, 1): entry L - 1 draws the end site (unused for a fixed end),
    entry x - 1 draws column x's predecessor, x = L - 1 .. 1. Returns a :class:`Band`
    (compact sites j, step indices k, the path's energy)."""
    offsets = jnp.asarray(lat.offsets, jnp.int32)
    wc = lat.compact_width
    t = jnp.asarray(temperature, fronts.dtype)
    j_end = jnp.asarray(end, jnp.int32) if end is not None else _draw(-fronts[-1] / t, uniforms[-1])
    xs_bond = cost if lat.is_bond else None

    def body(j, xs):
        front_prev, u, bond = xs
        pred = (j + offsets) % wc
        cand = front_prev[pred] if bond is None else front_prev[pred] + bond[:, j]
        logw = -cand / t
        k = _draw(logw, u)
        return pred[k], (j, k)

    xs = (fronts[:-1], uniforms[:-1], xs_bond)
    first, (js, ks) = jax.lax.scan(body, j_end, xs, reverse=True)
    j_all = jnp.concatenate([first[None], js])
    if lat.is_bond:
        energy = jnp.sum(cost[jnp.arange(lat.length - 1), ks, j_all[1:]])
    else:
        energy = jnp.sum(cost[jnp.arange(lat.length), j_all])
    return Band(j=j_all, k=ks.astype(jnp.int8), energy=energy)


def uniforms_of(words: jax.Array, dtype) -> jax.Array:
    """Uniforms in (0, 1) from uint32 words, exact in ``dtype``: (w + 1/2) 2**-32 in
    float64; float32 keeps the word's top 24 bits, (w >> 8 + 1/2) 2**-24."""
    if jnp.dtype(dtype) == jnp.float64:
        return (words.astype(jnp.float64) + 0.5) * 2.0**-32
    return ((words >> 8).astype(jnp.float32) + 0.5) * jnp.float32(2.0**-24)
