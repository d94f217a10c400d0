"""The built-in carries (the running total, the previous band, the bands and fields at
the waiting times, the refresh times and counts) and the exact integer arithmetic of the
two-time density correlation."""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear.core import cells
from jaxshear.core.ties import CHOICE_DTYPE
from jaxshear.dynamics.observables.base import Carry, Step


# --- the built-in carries ---------------------------------------------------------------
def _total_init(model, levels):
    return {"total": jnp.sum(levels.astype(jnp.int64))}


def _total_update(step: Step):
    new = jnp.sum(step.new_levels.astype(jnp.int64))
    return {"total": step.carry["total"] + new - step.old_sum}


def _band_init(model, levels):
    lat = model.lattice
    leaves = {"prev_j": jnp.zeros(lat.length, jnp.int32)}
    if lat.has_bond_steps:
        leaves["prev_k"] = jnp.zeros(lat.length - 1, CHOICE_DTYPE)
    return leaves


def _band_update(step: Step):
    leaves = {"prev_j": step.band.j}
    if "prev_k" in step.carry:
        leaves["prev_k"] = step.band.k
    return leaves


def _waiting_init(model, levels):
    lat, n = model.lattice, len(model.waiting_times)
    leaves = {"tw_j": jnp.zeros((n, lat.length), jnp.int32)}
    if lat.has_bond_steps:
        leaves["tw_k"] = jnp.zeros((n, lat.length - 1), CHOICE_DTYPE)
    return leaves


def _waiting_bands(step: Step):
    """The bands B_{t_w} of every waiting time, (n_tw, L) rows and (n_tw, L - 1) steps
    (None for sites): those stored, and this step's band at its own waiting time. A
    waiting time not reached yet holds zeros (its entries are missing, first_step)."""
    now = (jnp.asarray(step.model.waiting_times, jnp.int64) == step.t)[:, None]
    j = jnp.where(now, step.band.j[None, :], step.carry["tw_j"])
    k = None
    if "tw_k" in step.carry:
        k = jnp.where(now, step.band.k[None, :], step.carry["tw_k"])
    return j, k


def _waiting_update(step: Step):
    j, k = _waiting_bands(step)
    return {"tw_j": j} if k is None else {"tw_j": j, "tw_k": k}


def _times_init(model, levels):
    shape = model.lattice.internal_shape
    return {
        "last_refresh": jnp.full(shape, -1, jnp.int32),  # -1: not refreshed yet
        "refreshed_since": jnp.zeros(len(model.waiting_times), jnp.int64),
    }


def _unchanged(leaves: tuple[str, ...]) -> Callable:
    """The update of a carry that changes only where its ``write`` writes."""
    return lambda step: {name: step.carry[name] for name in leaves}


def _times_write(model, leaves, index, t, new_levels=None):
    """Per waiting time, the cells refreshed for the first time since t_w (those of this
    step's refreshed cells whose last refresh came before t_w), then those cells get t. One
    read of the refreshed cells, and a write that depends on it (max(old, t) = t, old < t): XLA
    then orders the read before the in-place write instead of copying the array."""
    old = leaves["last_refresh"][index]  # (samples, cells)
    tw = jnp.asarray(model.waiting_times, jnp.int64)[None, :, None]
    first_time = (old.astype(jnp.int64)[:, None, :] < tw) & (t >= tw)
    new = jnp.maximum(old, jnp.asarray(t, jnp.int32))
    return {
        "last_refresh": cells.write(leaves["last_refresh"], index, new),
        "refreshed_since": leaves["refreshed_since"] + jnp.sum(first_time, axis=2),
    }


AGE_BINS = tuple(2**b for b in range(33))  # ages in [2**b, 2**(b + 1)): b = 0..32


def _age_histogram(step: Step):
    """The cells per age bin at t: age t - (the step of the cell's last refresh), t + 1
    for a cell not refreshed yet (at least 1: the field at t has had t refreshes); bin b
    holds the ages in [2**b, 2**(b + 1))."""
    age = step.t - step.carry["last_refresh"].astype(jnp.int64)
    b = 63 - jax.lax.clz(age)  # floor(log2(age)), exact in integers
    bins = jnp.arange(len(AGE_BINS), dtype=jnp.int64)
    return jnp.sum(b.reshape(-1, 1) == bins, axis=0, dtype=jnp.int64)


REFRESH_K = tuple(2**i for i in range(16))  # refreshed at least k times, k = 1, 2, 4, ...


def _counts_init(model, levels):
    return {
        "refresh_count": jnp.zeros(model.lattice.internal_shape, jnp.int32),
        "refreshed_at_least": jnp.zeros(len(REFRESH_K), jnp.int64),
    }


def _counts_write(model, leaves, index, t, new_levels=None):
    """The cells whose count of refreshes reaches k with this step's refresh, and the
    counts of the refreshed cells one up."""
    new = leaves["refresh_count"][index] + 1  # (samples, cells)
    k = jnp.asarray(REFRESH_K, jnp.int32)[None, :, None]
    reached = jnp.sum(new[:, None, :] == k, axis=2, dtype=jnp.int64)
    return {
        "refresh_count": cells.write(leaves["refresh_count"], index, new),
        "refreshed_at_least": leaves["refreshed_at_least"] + reached,
    }


INT64_MAX = 2**63 - 1


def slot_dtype(model) -> np.dtype:
    """dtype of the levels kept per waiting time (density_correlation): the smallest
    unsigned integer with room for the levels 0..max_level and an empty mark above them
    (uint8, uint16, uint32), int64 with the mark -1 beyond 2**32 - 2."""
    for dt in (np.uint8, np.uint16, np.uint32):
        if model.max_level < np.iinfo(dt).max:
            return np.dtype(dt)
    return np.dtype(np.int64)


def _empty_mark(dtype: np.dtype) -> int:
    """The mark of a cell a slot has not written (not a level)."""
    return -1 if dtype == np.dtype(np.int64) else int(np.iinfo(dtype).max)


def level_split(max_level: int, n_cells: int) -> tuple[int, int]:
    """(h, p): density_correlation splits each level m < 2**B (B = max_level's bit length)
    into p parts of h bits, m = sum_i m_i 2**(h i), so that every sum over the cells of a
    product of two parts fits int64: n_cells (2**h - 1)**2 <= 2**63 - 1. p is the smallest
    from 2 on that allows it (2 for every lattice below 2**31 cells at 32 bits: h = 16);
    p = B, h = 1 always does (n_cells <= 2**63 - 1)."""
    bits = max(1, int(max_level).bit_length())
    for p in range(2, bits + 1):
        h = -(-bits // p)
        if n_cells * (2**h - 1) ** 2 <= INT64_MAX:
            return h, p
    h, p = 1, max(2, bits)
    assert n_cells * (2**h - 1) ** 2 <= INT64_MAX, n_cells
    return h, p


def _split_of(model) -> tuple[int, int]:
    return level_split(model.max_level, model.lattice.n_cells)


def _correlation_moments(model) -> tuple[str, ...]:
    """The sums over the cells of a record entry of density_correlation (a = the levels
    at t_w, b = at t, a_i and b_i their h-bit parts): sum a, sum b, sum a_i a_j (i <= j)
    and sum a_i b_j (every i, j)."""
    _h, p = _split_of(model)
    aa = [f"a{i}a{j}" for i in range(p) for j in range(i, p)]
    ab = [f"a{i}b{j}" for i in range(p) for j in range(p)]
    return ("a", "b", *aa, *ab)


def _correlation_bound(model) -> int:
    """The largest moment: the level sums (<= n max_level) or a sum of part products."""
    n = model.lattice.n_cells
    h, _p = _split_of(model)
    return max(n * model.max_level, n * (2**h - 1) ** 2)


def _slots_init(model, levels):
    """Per waiting time t_i a slot, a field of levels: slot 0 holds the initial field and
    gets the refreshes of the steps before t_0; slot i > 0 gets those of the steps t_{i-1}
    .. t_i - 1 and is empty (the mark) elsewhere. The field at t_i is then, cell by cell,
    the level of the last slot 0..i that has one."""
    dt = slot_dtype(model)
    n = len(model.waiting_times)
    first = levels.astype(dt)[None]
    rest = jnp.full((n - 1, *levels.shape), _empty_mark(dt), dt)
    return {"tw_levels": jnp.concatenate([first, rest])}


def _slots_write(model, leaves, index, t, new_levels):
    """The refreshed cells' fresh levels into the slot of step t (the first waiting time
    after t): one read of those cells there and a write that depends on it (after the last
    waiting time the read levels are written back: nothing changes), so that XLA writes
    in place. O(L) per step whatever the number of waiting times."""
    tw = jnp.asarray(model.waiting_times, jnp.int64)
    slots = leaves["tw_levels"]
    slot = jnp.minimum(jnp.sum(tw <= t), tw.shape[0] - 1).astype(jnp.int32)
    at = (index[0], jnp.full(index[0].shape, slot, jnp.int32), *index[1:])
    old = slots[at]  # (samples, cells)
    new = jnp.where(t < tw[-1], new_levels.astype(slots.dtype), old)
    return {"tw_levels": cells.write(slots, at, new)}


def _slots_memory(model) -> str:
    n, cells_, item = len(model.waiting_times), model.lattice.n_cells, slot_dtype(model).itemsize
    total = n * cells_ * item
    return (
        f"density_correlation keeps a field of levels per waiting time: {n} waiting times x "
        f"{cells_} cells x {item} bytes per level = {total} bytes ({total / 2**20:.1f} MiB) "
        "per sample; fewer [aging] waiting times (steps or t_over_N) need less"
    )


def _correlation(step: Step):
    """Per waiting time, the moments of the levels a at t_w (from the slots) and b at t
    (the stored field), summed over the cells (int64, exact: see level_split). Column by
    column (the first axis of the internal layout), every waiting time at once: the
    temporaries are a column's, not a field's (a field-wide pass kept some ten int64
    arrays of the field's size, 80 bytes per cell per sample, measured)."""
    model = step.model
    h, p = _split_of(model)
    slots = step.carry["tw_levels"]  # (waiting times, *internal)
    n_tw = slots.shape[0]
    mark = jnp.asarray(_empty_mark(slots.dtype), slots.dtype)
    low = jnp.int64(2**h - 1)

    def parts(v):
        return [(v >> (h * i)) & low for i in range(p)]

    def column(x, out):
        b = model.decode(jax.lax.dynamic_index_in_dim(step.field, x, 0, False)).reshape(1, -1)
        s = jax.lax.dynamic_index_in_dim(slots, x, 1, False).reshape(n_tw, -1)
        # the level at t_w: that of the last slot 0..w holding one (slot 0 always does)
        filled = [s[0]]
        for w in range(1, n_tw):
            filled.append(jnp.where(s[w] != mark, s[w], filled[-1]))
        a = jnp.stack(filled).astype(jnp.int64)  # (waiting times, cells)
        a_parts, b_parts = parts(a), parts(b)
        sums = [jnp.sum(a, axis=1), jnp.broadcast_to(jnp.sum(b), (n_tw,))]
        sums += [jnp.sum(a_parts[i] * a_parts[j], axis=1) for i in range(p) for j in range(i, p)]
        sums += [jnp.sum(a_parts[i] * b_parts[j], axis=1) for i in range(p) for j in range(p)]
        return out + jnp.stack(sums, axis=1)

    out = jnp.zeros((n_tw, len(_correlation_moments(model))), jnp.int64)
    return jax.lax.fori_loop(0, step.field.shape[0], column, out)  # (waiting times, moments)


def correlation_value(raw, count: int, model) -> float:
    """C(t_w, t) of one sample from its moments at one step (``count`` 1; NaN for the sums
    over a window, which give no correlation): the connected correlation over the n cells,
    [n sum ab - sum a sum b] / [n sum a**2 - (sum a)**2], numerator and denominator in
    Python integers, rounded once; NaN where the field at t_w is uniform (denominator 0)."""
    if count != 1:
        return math.nan
    n = model.lattice.n_cells
    h, p = level_split(model.max_level, n)
    sa, sb, *rest = (int(r) for r in raw)
    n_aa = p * (p + 1) // 2
    aa, ab = rest[:n_aa], rest[n_aa:]
    pairs = [(i, j) for i in range(p) for j in range(i, p)]
    saa = sum(
        (1 if i == j else 2) * (v << (h * (i + j))) for (i, j), v in zip(pairs, aa, strict=True)
    )
    cross = [(i, j) for i in range(p) for j in range(p)]
    sab = sum(v << (h * (i + j)) for (i, j), v in zip(cross, ab, strict=True))
    den = n * saa - sa * sa
    if den == 0:
        return math.nan
    return (n * sab - sa * sb) / den


TOTAL = Carry("total", _total_init, _total_update)
REFRESH_TIMES = Carry(
    "refresh_times",
    _times_init,
    _unchanged(("last_refresh", "refreshed_since")),
    write=_times_write,
)
REFRESH_COUNTS = Carry(
    "refresh_counts",
    _counts_init,
    _unchanged(("refresh_count", "refreshed_at_least")),
    write=_counts_write,
)
WAITING_BANDS = Carry("waiting_bands", _waiting_init, _waiting_update)
WAITING_FIELDS = Carry(
    "waiting_fields",
    _slots_init,
    _unchanged(("tw_levels",)),
    write=_slots_write,
    memory=_slots_memory,
)
PREVIOUS_BAND = Carry("previous_band", _band_init, _band_update)
