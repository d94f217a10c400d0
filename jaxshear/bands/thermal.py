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

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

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


def check_temperature(temperature) -> float:
    """A temperature for the Gibbs band: a finite real T > 0 (T = 0 is the minimal path:
    :func:`jaxshear.find_band`), else a one-line error naming the field, value and rule."""
    if isinstance(temperature, bool) or not isinstance(
        temperature, int | float | np.integer | np.floating
    ):
        raise TypeError(f"temperature must be a real number > 0, got {temperature!r}")
    t = float(temperature)
    if not (np.isfinite(t) and t > 0):
        raise ValueError(
            f"temperature must be finite and > 0 (T = 0 is the minimal path: find_band), "
            f"got {temperature!r}"
        )
    return t


# --- the public statics ----------------------------------------------------------------
DTYPES = {"float32": jnp.float32, "float64": jnp.float64}


def _prepared(
    density,
    lattice,
    disorder,
    branches,
    segments,
    objective,
    start_row,
    end_row,
    temperature,
    dtype,
):
    """Validated inputs: (Lattice, internal cost as a NumPy array of ``dtype``, compact
    start, compact end, T) or a one-line error naming the field, value and rule."""
    from jaxshear.bands.transfer import _check_reachable, _lattice_of_field, _short
    from jaxshear.core.lattice import DISORDERS, LATTICES, check_ends

    if lattice not in LATTICES:
        raise ValueError(f"lattice must be one of {LATTICES}, got {_short(lattice)}")
    if disorder not in DISORDERS:
        raise ValueError(f"disorder must be one of {DISORDERS}, got {_short(disorder)}")
    if objective not in ("min", "max"):
        raise ValueError(f"objective must be 'min' or 'max', got {_short(objective)}")
    if dtype not in DTYPES:
        raise ValueError(f"dtype must be one of {tuple(DTYPES)}, got {_short(dtype)}")
    t = check_temperature(temperature)
    arr = np.asarray(density)
    if np.issubdtype(arr.dtype, np.bool_) or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise TypeError(f"density must hold real numbers, got dtype {arr.dtype}")
    lat = _lattice_of_field(arr, lattice, disorder, branches, segments)
    check_ends(lat, start_row, end_row)
    if end_row is not None:
        _check_reachable(lat, start_row, end_row)
    internal = lat.to_internal(arr).astype(np.float64)
    if not np.all(np.isfinite(internal)):
        raise ValueError("density must be finite on every cell of the lattice")
    cost = (-internal if objective == "max" else internal).astype(DTYPES[dtype])
    start = None if start_row is None else lat.compact_site(0, start_row)
    end = None if end_row is None else lat.compact_site(lat.length - 1, end_row)
    return lat, cost, start, end, t


def _log_z(lat, cost, t, start, end):
    if lat.is_hierarchical:
        from jaxshear.bands import hierarchical

        geometry = (lat.generations, lat.segments, lat.branches)
        return -hierarchical.full_recursion(cost, *geometry, t).costs[0] / t
    return log_partition(free_energy_fronts(lat, cost, t, start), t, end)


_log_z_jit = jax.jit(_log_z, static_argnums=(0, 3, 4))


def partition_function(
    density,
    lattice: str = "square",
    disorder: str = "site",
    *,
    temperature: float,
    branches: int = 2,
    segments: int = 2,
    objective: str = "min",
    start_row: int | None = None,
    end_row: int | None = None,
    dtype: str = "float64",
) -> float:
    """log Z of one density field: Z = sum over the spanning directed paths of
    exp(-E(path) / T) (exp(+E / T) with objective "max"), E the summed density along the
    path (L sites or L - 1 bonds). The field's layout, lattices, disorders and fixed ends
    are those of :func:`jaxshear.find_band`; T > 0 (T = 0 is find_band's minimal path).
    Computed by the forward log-sum-exp scan in ``dtype`` ("float64" or "float32").
    The free energy per cell of the band is -T log Z / L."""
    lat, cost, start, end, t = _prepared(
        density,
        lattice,
        disorder,
        branches,
        segments,
        objective,
        start_row,
        end_row,
        temperature,
        dtype,
    )
    with jax.enable_x64(True):
        return float(_log_z_jit(lat, jnp.asarray(cost), t, start, end))


class GibbsBands(NamedTuple):
    """Paths drawn from the Gibbs measure of one field (see :func:`sample_bands`)."""

    rows: np.ndarray  # (samples, L) row y of each path in each column
    step_index: np.ndarray  # (samples, L - 1) index of the step from x to x + 1
    energy: np.ndarray  # (samples,) the path's summed density
    log_z: float  # log Z of the field


def _sample(lat, cost, t, start, end, words):
    u = jax.vmap(lambda w: uniforms_of(w, cost.dtype))(words)
    if lat.is_hierarchical:
        from jaxshear.bands import hierarchical

        n, s, b = lat.generations, lat.segments, lat.branches
        pyr = hierarchical.full_recursion(cost, n, s, b, t)

        def one(uu):
            blocks = hierarchical.band_blocks(
                pyr, cost, n, s, b, draw=hierarchical.gibbs_draw(uu, t, n, s)
            )
            return blocks.rows, jnp.sum(hierarchical.band_cells(blocks, s, b))

        rows, energy = jax.vmap(one)(u)
        k = jnp.zeros((rows.shape[0], lat.length - 1), jnp.int8)
        return rows, k, energy, -pyr.costs[0] / t
    fronts = free_energy_fronts(lat, cost, t, start)
    bands = jax.vmap(lambda uu: sample_band(lat, cost, fronts, t, uu, end))(u)
    return bands.j, bands.k, bands.energy, log_partition(fronts, t, end)


_sample_jit = jax.jit(_sample, static_argnums=(0, 3, 4))


def sample_bands(
    density,
    lattice: str = "square",
    disorder: str = "site",
    *,
    temperature: float,
    samples: int = 1,
    seed: int = 0,
    branches: int = 2,
    segments: int = 2,
    objective: str = "min",
    start_row: int | None = None,
    end_row: int | None = None,
    dtype: str = "float64",
) -> GibbsBands:
    """``samples`` paths drawn independently from the Gibbs measure of one field,
    P(path) = exp(-E(path) / T) / Z (exp(+E / T) with objective "max"), by the forward
    scan of :func:`partition_function` and a backward sampling. Draw i uses the words of
    (seed, i) (:func:`jaxshear.core.rng.thermal_words`, step 0): the same paths for any
    ``samples`` covering i, and, in float32 and float64, the same words."""
    from jaxshear.core import rng

    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= rng.MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, 2**63 - 1], got {seed!r}")
    lat, cost, start, end, t = _prepared(
        density,
        lattice,
        disorder,
        branches,
        segments,
        objective,
        start_row,
        end_row,
        temperature,
        dtype,
    )
    with jax.enable_x64(True):
        keys = jax.vmap(lambda i: rng.sample_key(jnp.int64(seed), i))(jnp.arange(samples))
        count = lat.length
        if lat.is_hierarchical:
            from jaxshear.bands.hierarchical import block_count

            count = block_count(lat.generations, lat.segments)
        words = jax.vmap(lambda k: rng.thermal_words(k, 0, count))(keys)
        j, k, energy, log_z = (
            np.asarray(a) for a in _sample_jit(lat, jnp.asarray(cost), t, start, end, words)
        )
    x = np.arange(lat.length)
    rows = np.asarray(lat.rows(x[None, :], j.astype(np.int64)))
    energy = -energy if objective == "max" else energy
    return GibbsBands(
        rows=rows,
        step_index=k.astype(np.int64),
        energy=energy.astype(np.float64),
        log_z=float(log_z),
    )
