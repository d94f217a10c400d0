"""The observables, as one registry: each :class:`Observable` entry says what it is (name,
long name, units, where the paper shows it), what it needs carried across steps (a
:class:`Carry`), how its exact integer record of one step is computed, its extra
dimensions, how its records reduce to values on the host and the variables derived from
it. The compiled step, the recorder, the results, the netCDF file and the checkpoints all
read this registry, so that adding an observable is one :func:`register` call (or one
entry in :data:`BUILTIN`). What each observable is: docs/model.md ("Time and
observables"); how to add one: docs/api.md ("Adding an observable").
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
import types
import warnings
from collections.abc import Callable
from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear import cells
from jaxshear.ties import CHOICE_DTYPE


class Step:
    """What one step gives the observables and carries to compute from (inside the traced
    step, for one sample): the model, the carried leaves of the state before the step
    (``carry``, a dict), the band B_t (``band``: a :class:`jaxshear.transfer.Band`, rows
    ``j`` and steps ``k``), its level sum ``band_sum`` (int64), the step ``t`` (None where
    no step is being taken), for the updates of the carries after the refresh, the band's
    fresh levels ``new_levels`` of the refreshed cells (the band's first; None while
    measuring) with ``old_sum``, their level sum before the refresh (the band's unless the
    refresh zone is wider: :mod:`jaxshear.refresh`), and the stored field ``field``
    (internal layout; for the observables computed at the grid points only, ``at_points``:
    None in the time step)."""

    __slots__ = (
        "at_point", "band", "band_sum", "carry", "field", "model", "new_levels", "old_sum", "t",
    )  # fmt: skip

    def __init__(
        self,
        model,
        carry: dict,
        band,
        band_sum,
        new_levels=None,
        t=None,
        at_point=None,
        field=None,
        old_sum=None,
    ):
        self.model, self.carry, self.band = model, carry, band
        self.band_sum, self.new_levels, self.t = band_sum, new_levels, t
        self.old_sum = band_sum if old_sum is None else old_sum
        self.at_point = at_point  # whether t is a recorded grid point (None: it is)
        self.field = field

    @property
    def lattice(self):
        return self.model.lattice


@dataclasses.dataclass(frozen=True)
class Carry:
    """State carried across steps for observables, shared by those that name it.

    init(model, levels) -> dict of leaves of one sample (``levels``: the initial field's
    integer levels m, internal layout); update(step) -> the leaves after the step's refresh.
    Their bytes come from the shapes ``init`` traces to (:mod:`jaxshear.memory`). Leaf
    names are unique over all carries (they name the checkpoint's arrays ``state.<leaf>``).
    write(model, leaves, index, t, new_levels) -> leaves: for carries with field-shaped
    leaves, their update at the refreshed cells at step t (the band's, and the refresh
    zone's beside it: :mod:`jaxshear.refresh`), at batch level (``leaves``: the
    batch's, sample axis first, after ``update``; ``index``: one integer array per axis of
    a sample's field, sample indices first, each (samples, cells); ``new_levels``: the
    refreshed cells' fresh integer levels, (samples, cells)), written without a scatter
    (:func:`jaxshear.cells.write`), which would keep XLA from compiling the steps of a
    chunk into one kernel.
    memory(model) -> None, or a phrase that says what its bytes are and what sets them
    (for the message that refuses a sample that does not fit the memory budget).
    """

    name: str
    init: Callable
    update: Callable
    write: Callable | None = None
    memory: Callable | None = None


@dataclasses.dataclass(frozen=True)
class Dim:
    """An extra dimension of an observable's values (after sample and time): its name, its
    coordinate values and their meaning."""

    name: str
    values: tuple
    long_name: str
    units: str = "1"


@dataclasses.dataclass(frozen=True)
class Panel:
    """Where and how an observable is drawn (:mod:`jaxshear.plots`).

    figure: "observables" (one panel against t/N, a curve per size, Figs. 2-3) or "aging"
    (two-time: a curve per waiting time, a row per size).
    label: the y label (the observables figure) or the symbol (aging: "q" for q(t_w, t)).
    yscale: "log", or "symlog" (linear near 0, for a variable that can change sign).
    transform(mean, N) and error(sem, N): what is plotted of the mean and of its standard
    error (None: as they are).
    relabel(lo, hi, mean, objective): the label of the derived variable the panel shows
    when the law is not the paper's uniform one or the objective is "max" (None: the
    panel shows the observable itself, never a derived variable).
    against_tw: the aging figure draws a second panel against (t - t_w) / t_w.
    """

    figure: str
    label: str
    yscale: str = "log"
    transform: Callable | None = None
    error: Callable | None = None
    relabel: Callable | None = None
    against_tw: bool = False


@dataclasses.dataclass(frozen=True)
class Derived:
    """A variable derived from an observable's ensemble mean: ``sign * (reference -
    mean)``, where (reference, sign) = reference(refresh law, objective, bits); its
    standard error is the observable's. long_name(reference) describes it."""

    name: str
    reference: Callable
    long_name: Callable


@dataclasses.dataclass(frozen=True)
class Observable:
    """One observable.

    record: the name of its raw per-step record (exact int64, shape ``shape``, or
    ``shape + (len(moments),)`` with moments).
    compute(step) -> its record for the band of one step (int64, the shape of ``dims``,
    with a last axis of its moments if it has them).
    value(raw_sum, count, model) -> the mean over ``count`` steps from the summed record
    (Python ints in, a float out: formed exactly and rounded once; ``model``: the
    :class:`jaxshear.dynamics.Model` the record was computed for); with moments,
    ``raw_sum`` is the tuple of the summed moments of one entry (Python ints) and the
    value reduces them to one number.
    moments: names of the integer sums an entry's value is formed from (a last axis of the
    record, not of the value: the record of an entry is several exact sums, e.g. the
    moments of a correlation), or a callable(model) -> them; () for one sum per entry.
    carries: the :class:`Carry` definitions it reads. dims: its extra dimensions, or
    a callable(model) -> them (dimensions set by the model, e.g. its waiting times).
    missing_at_zero: it compares with the previous band (no value at t = 0).
    first_step(model): None, or the first step of every entry (an int array of the
    entry's shape): the value at t and the average over a window are missing (NaN) where
    the step, or the window's first step, comes before it (the waiting times).
    waiting_times: it needs the model's waiting times.
    at_points: computed only where t is a recorded grid point (its O(cells) work there
    only: the host measures the state at every grid point; the time step records 0), so
    its window averages are missing.
    lattices: the lattices it is defined on. bound(model): an upper bound of one step's
    record (None: the cells times the larger of the top level and the width).
    derived: variables derived from its mean. panel: where a figure draws it
    (:class:`Panel`; None: in no figure).

    An observable is a value: a model holds the definitions themselves, so that what is
    compiled for a model is what the model computes. Its ``repr`` is its name.
    """

    name: str
    long_name: str  # what it is, with what it counts or measures
    units: str  # UDUNITS: "1" for densities, counts and positions (the meaning in long_name)
    paper: str  # where the paper shows it
    record: str
    compute: Callable
    value: Callable
    carries: tuple[Carry, ...] = ()
    dims: tuple[Dim, ...] = ()
    missing_at_zero: bool = False
    lattices: tuple[str, ...] = ("square", "tilted", "hierarchical")
    bound: Callable | None = None
    derived: tuple[Derived, ...] = ()
    first_step: Callable | None = None
    waiting_times: bool = False
    at_points: bool = False
    moments: tuple[str, ...] | Callable = ()
    panel: Panel | None = None

    def __repr__(self) -> str:
        return f"Observable({self.name!r})"

    def moments_of(self, model=None) -> tuple[str, ...]:
        if callable(self.moments):
            if model is None:
                raise ValueError(f"the moments of {self.name} depend on the model")
            return tuple(self.moments(model))
        return tuple(self.moments)

    def record_shape_of(self, model=None) -> tuple[int, ...]:
        """Shape of one step's record: the value's, with the moments' axis last if any."""
        moments = self.moments_of(model)
        return self.shape_of(model) + ((len(moments),) if moments else ())

    def dims_of(self, model=None) -> tuple[Dim, ...]:
        if callable(self.dims):
            if model is None:
                raise ValueError(f"the dimensions of {self.name} depend on the model")
            return self.dims(model)
        return self.dims

    def shape_of(self, model=None) -> tuple[int, ...]:
        return tuple(len(d.values) for d in self.dims_of(model))

    def width_of(self, model=None) -> int:
        """Entries of one step's record (its moments included)."""
        return math.prod(self.record_shape_of(model))

    def value_width_of(self, model=None) -> int:
        """Entries of its value at one point (one per entry of ``dims``)."""
        return math.prod(self.shape_of(model))

    @property
    def shape(self) -> tuple[int, ...]:
        return self.shape_of()

    @property
    def width(self) -> int:
        return self.width_of()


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


# --- the built-in records and values ---------------------------------------------------
def _hamming(step: Step):
    band, carry = step.band, step.carry
    differs = band.j != carry["prev_j"]
    if "prev_k" in carry:
        differs = differs[1:] | (band.k != carry["prev_k"])
    return jnp.sum(differs, dtype=jnp.int64)


JUMP_FRACTION = (1, 2)  # a jump: B_t differs from B_{t-1} at more than 1/2 of its positions


def _is_jump(step: Step):
    """1 if B_t differs from B_{t-1} at more than half of the band's positions (the
    Hamming distance's positions), else 0."""
    a, b = JUMP_FRACTION
    return (b * _hamming(step) > a * step.lattice.positions).astype(jnp.int64)


def _jump(step: Step):
    lat = step.lattice
    x = jnp.arange(lat.length)
    dy = (lat.rows(x, step.band.j) - lat.rows(x, step.carry["prev_j"])) % lat.width
    return jnp.sum(jnp.minimum(dy, lat.width - dy), dtype=jnp.int64)


def _displacement(step: Step):
    steps = jnp.asarray(step.lattice.steps, jnp.int64)
    return jnp.sum(steps[step.band.k.astype(jnp.int32)])


HASH_PRIME = 2**31 - 1
HASH_BASE = 16807


def band_hash(lat, band) -> jax.Array:
    """sum over positions x of (c_x + 1) * 16807**x mod 2**31 - 1 (int64), where c_x is
    the band's cell at x: its compact site for sites, site and step for bonds, the bond's
    row in column x on the hierarchical lattice (a band is given by its rows there)."""
    if lat.has_bond_steps:
        cells = band.j[1:].astype(jnp.int64) * lat.n_steps + band.k.astype(jnp.int64)
    else:
        cells = band.j.astype(jnp.int64)
    powers = [1]
    for _ in range(cells.shape[0] - 1):
        powers.append(powers[-1] * HASH_BASE % HASH_PRIME)
    terms = (cells + 1) * jnp.asarray(powers, jnp.int64) % HASH_PRIME
    return jnp.sum(terms) % HASH_PRIME


def _overlap(step: Step):
    """Per waiting time, the positions where B_t and B_{t_w} coincide (the positions of
    the Hamming distance: columns for sites, bond positions for bonds)."""
    j, k = _waiting_bands(step)
    same = step.band.j[None, :] == j
    if k is not None:
        same = same[:, 1:] & (step.band.k[None, :] == k)
    return jnp.sum(same, axis=1, dtype=jnp.int64)


def _waiting_dims(model) -> tuple[Dim, ...]:
    return (
        Dim(
            "waiting_time",
            tuple(range(len(model.waiting_times))),
            "index of the waiting time t_w (waiting_time_steps: t_w in steps, per size)",
        ),
    )


def _from_waiting_times(model) -> np.ndarray:
    """The first step of each entry of a two-time observable: its waiting time."""
    return np.asarray(model.waiting_times, np.int64)


def per_cell(raw: int, count: int, model) -> float:
    """The mean fraction of the lattice's cells."""
    return raw / (count * model.lattice.n_cells)


def not_per_cell(raw: int, count: int, model) -> float:
    """1 minus the mean fraction of the lattice's cells."""
    n = model.lattice.n_cells
    return (count * n - raw) / (count * n)


def per_position(raw: int, count: int, model) -> float:
    """The mean fraction of the band's positions (columns for sites, bond positions for
    bonds)."""
    return raw / (count * model.lattice.positions)


def per_step(raw: int, count: int, model) -> float:
    """The plain mean over the steps."""
    return raw / count


def per_step_and_column(raw: int, count: int, model) -> float:
    return raw / (count * model.lattice.length)


def density_of(cells: str) -> Callable:
    """The mean density of the ``cells`` ("off_cells" or "band_cells") from their level
    sum: a level m stands for (m + c) / 2**k, so n cells of level sum S have the mean
    density (2 S + 2c n) / (2**(k + 1) n)."""

    def value(raw: int, count: int, model) -> float:
        k, c2 = model.grid
        lat = model.lattice
        n = lat.band_cells if cells == "band_cells" else lat.n_cells - lat.band_cells
        return (2 * raw + c2 * n * count) / (2 ** (k + 1) * n * count)

    return value


def _sign(objective: str) -> float:
    return 1.0 if objective == "min" else -1.0


def _limit(law, objective, bits):
    lo, hi = law.bounds()
    return (hi if objective == "min" else lo), _sign(objective)


def _law_mean(law, objective, bits):
    return law.mean(bits), _sign(objective)


BUILTIN = (
    Observable(
        "mean_density",
        "mean density of the cells off the shear band",
        "1",
        "Fig. 2 (as 1 - <rho>)",
        record="offband_sum",
        compute=lambda step: step.carry["total"] - step.band_sum,
        value=density_of("off_cells"),
        carries=(TOTAL,),
        derived=(
            Derived(
                "mean_density_deficit",
                _limit,
                lambda ref: (
                    f"distance of the mean density off the band from its limit "
                    f"{ref:g} (the support's sup when minimising, inf when maximising)"
                ),
            ),
        ),
        panel=Panel(
            "observables",
            r"$1 - \langle\rho\rangle$",
            transform=lambda m, n: 1 - m,
            relabel=lambda lo, hi, mean, objective: (
                rf"${hi:g} - \langle\rho\rangle$"
                if objective == "min"
                else rf"$\langle\rho\rangle - {lo:g}$"
            ),
        ),
    ),
    Observable(
        "hamming_distance",
        "Hamming distance between successive shear bands: the number of positions "
        "where they differ (columns for sites, bond positions for bonds)",
        "1",
        "Fig. 3a",
        record="hamming",
        compute=_hamming,
        value=per_step,
        carries=(PREVIOUS_BAND,),
        missing_at_zero=True,
        panel=Panel(
            "observables",
            r"$d / N$",
            transform=lambda m, n: m / n,
            error=lambda s, n: s / n,
        ),
    ),
    Observable(
        "band_density",
        "mean density along the shear band before its refresh",
        "1",
        "Fig. 3b (as 0.5 - rho_SB)",
        record="band_sum",
        compute=lambda step: step.band_sum,
        value=density_of("band_cells"),
        derived=(
            Derived(
                "band_density_excess",
                _law_mean,
                lambda ref: (
                    f"mean of the law ({ref:g}) minus the band's mean density "
                    "(negated when maximising)"
                ),
            ),
        ),
        panel=Panel(
            "observables",
            r"$0.5 - \rho_{SB}$",
            yscale="symlog",
            transform=lambda m, n: 0.5 - m,
            relabel=lambda lo, hi, mean, objective: (
                rf"${mean:.4g} - \rho_{{SB}}$"
                if objective == "min"
                else rf"$\rho_{{SB}} - {mean:.4g}$"
            ),
        ),
    ),
    Observable(
        "band_jump",
        "mean shortest periodic displacement between successive shear bands, in rows "
        "(lattice spacings in y) per column",
        "1",
        "text: jumps of the band get smaller as time grows",
        record="jump",
        compute=_jump,
        value=per_step_and_column,
        carries=(PREVIOUS_BAND,),
        missing_at_zero=True,
        lattices=("square", "tilted"),
    ),
    Observable(
        "band_displacement",
        "transverse displacement of the shear band in rows (lattice spacings in y), "
        "unwrapped: y(L - 1) - y(0) summed over its steps",
        "1",
        "none (KPZ: its spread grows as L**(2/3) for the ground state)",
        record="displacement",
        compute=_displacement,
        value=per_step,
        lattices=("square", "tilted"),
    ),
    Observable(
        "band_hash",
        "hash of the shear band's cells (a diagnostic to compare trajectories)",
        "1",
        "none: sum over x of (c_x + 1) * 16807**x mod 2**31 - 1, c_x the band's cell",
        record="hash",
        compute=lambda step: band_hash(step.lattice, step.band),
        value=per_step,
    ),
)
AGING = (
    Observable(
        "band_overlap",
        "band overlap q(t_w, t): the fraction of the band's positions (columns for sites, "
        "bond positions for bonds) where B_t coincides with B_{t_w}",
        "1",
        "none (two-time quantity: the aging of the title)",
        record="overlap",
        compute=_overlap,
        value=per_position,
        carries=(WAITING_BANDS,),
        dims=_waiting_dims,
        first_step=_from_waiting_times,
        waiting_times=True,
        panel=Panel("aging", "q", against_tw=True),
    ),
    Observable(
        "jump_rate",
        "rate of jumps per step: steps where the shear band differs from the previous one "
        "at more than half of its positions (Hamming distance > positions / 2)",
        "1",
        "text: the jump probability decreases faster than exponentially with the density",
        record="jumps",
        compute=_is_jump,
        value=per_step,
        carries=(PREVIOUS_BAND,),
        missing_at_zero=True,
    ),
    Observable(
        "persistence",
        "persistence p(t_w, t): the fraction of the cells not refreshed in the steps "
        "t_w..t-1 (the field at t has had t refreshes)",
        "1",
        "none (two-time quantity: the age of the material)",
        record="not_persistent",
        compute=lambda step: step.carry["refreshed_since"],
        value=not_per_cell,
        carries=(REFRESH_TIMES,),
        dims=_waiting_dims,
        first_step=_from_waiting_times,
        waiting_times=True,
    ),
    Observable(
        "age_distribution",
        "distribution of the cells' ages (steps since their last refresh, t + 1 for a "
        "cell not refreshed yet): the fraction of the cells with ages in [2**b, 2**(b+1))",
        "1",
        "text: an inhomogeneous aging of the material",
        record="age_histogram",
        compute=_age_histogram,
        value=per_cell,
        carries=(REFRESH_TIMES,),
        dims=(Dim("age_bin", AGE_BINS, "lower edge 2**b of the age bin [2**b, 2**(b+1))"),),
        at_points=True,
    ),
    Observable(
        "refresh_count",
        "the fraction of the cells refreshed at least k times in the steps 0..t-1",
        "1",
        "text: until on average all sites have been refreshed a few times, a number of "
        "time steps of the order of N",
        record="refreshed_at_least",
        compute=lambda step: step.carry["refreshed_at_least"],
        value=per_cell,
        carries=(REFRESH_COUNTS,),
        dims=(Dim("refreshes", REFRESH_K, "k: the cells refreshed at least k times"),),
    ),
    Observable(
        "density_correlation",
        "two-time density correlation C(t_w, t): the connected correlation over the "
        "lattice's cells of the density at t_w and at t, normalised by its value at t = t_w",
        "1",
        "none (two-time quantity: the aging of the density field)",
        record="density_moments",
        compute=_correlation,
        value=correlation_value,
        carries=(WAITING_FIELDS,),
        dims=_waiting_dims,
        first_step=_from_waiting_times,
        waiting_times=True,
        at_points=True,
        moments=_correlation_moments,
        bound=_correlation_bound,
        panel=Panel("aging", "C"),
    ),
)


def _ground_sum(step: Step):
    """Level sum of the minimal band (the ground state) of the step's field: the T = 0
    sweep, run only for the observable that asks for it."""
    model = step.model
    lat = model.lattice
    if lat.is_hierarchical:  # the exact recursion of the whole field (O(b**n N))
        from jaxshear import hierarchical

        geometry = (lat.generations, lat.segments, lat.branches)
        pyramid = hierarchical.full_recursion(step.field, *geometry)
        ground = hierarchical.band_blocks(pyramid, step.field, *geometry)
        band_cells = hierarchical.band_cells(ground, lat.segments, lat.branches)
    else:
        ground = model.solve(step.field, cells=not model.arithmetic.exact)
        band_cells = ground.cells
    if model.arithmetic.exact:
        energy = ground.energy.astype(jnp.int64)
        if model.objective == "max":  # the sweep summed max_level - m
            return model.lattice.band_cells * model.max_level - energy
        return energy
    return jnp.sum(model.decode(band_cells))


def _energy_excess(step: Step):
    """The band's level sum above the ground state's (below it when maximising): >= 0,
    0 at T = 0 where the band is the ground state."""
    excess = step.band_sum - _ground_sum(step)
    return excess if step.model.objective == "min" else -excess


def per_band_cell_density(raw: int, count: int, model) -> float:
    """A level difference per band cell as a density (the offset c cancels)."""
    return raw / (count * model.lattice.band_cells * 2 ** model.grid[0])


def log_paths(model) -> float:
    """ln M, M = (starting sites) K**(L - 1): the number of spanning paths from the
    start (all of them with a free start), at most the number that reach a fixed end; on
    the hierarchical lattice b**(1 + s + ... + s**(n-1)), every path."""
    lat = model.lattice
    if lat.is_hierarchical:  # one branch per band block: b**(sum_k s**k) paths
        return sum(lat.segments**k for k in range(lat.generations)) * math.log(lat.branches)
    starts = 1 if model.start_row is not None else lat.compact_width
    return math.log(starts) + (lat.length - 1) * math.log(len(lat.offsets))


def _free_energy_bound(model) -> int:
    """An upper bound of G (levels; see :func:`_free_energy`): the band's cells times the
    top level, plus T ln M (T in level units) with a fixed end."""
    bound = model.lattice.band_cells * model.max_level + 1
    if model.end_row is not None:
        bound += math.ceil(model.temperature * 2 ** model.grid[0] * log_paths(model))
    return bound


def free_energy_bits(model) -> int:
    """The fraction bits s of the free energy's fixed-point record: G 2**s < 2**53, so
    that its resolution is the rounding of float64 at the bound of G."""
    return max(0, 53 - _free_energy_bound(model).bit_length())


@functools.lru_cache(maxsize=64)
def free_energy_form(model) -> tuple[int, Fraction, Fraction, int]:
    """(s, a n, T ln M, sign) of :func:`free_energy_value` (levels; ``a n`` the offset of
    the stored levels' energy from the cost's, for the n cells of a band)."""
    k, c2 = model.grid
    cells_n = model.lattice.band_cells
    if model.objective == "min":
        shift, sign = Fraction(c2 * cells_n, 2), 1
    else:
        shift, sign = -Fraction((2 * model.max_level + c2) * cells_n, 2), -1
    t_ln_m = Fraction(model.temperature * 2.0**k * log_paths(model))
    return free_energy_bits(model), shift, t_ln_m, sign


def _free_energy(step: Step):
    """The free energy's record, G 2**s rounded to an integer, where
    G = -T ln(Z_e / M) >= 0 (T in level units, Z_e the sum of exp(-e / T) over the spanning
    paths, e a path's sum of stored levels: m, or max_level - m when maximising; M: see
    :func:`log_paths`). At T = 0, G is the minimal e, exact; at T > 0 it comes from the
    Gibbs band's log Z (float64 from the mode's log Z, rounded to the grid 2**-s)."""
    model = step.model
    s, shift, _, _ = free_energy_form(model)
    if step.band.log_z is None:  # T = 0: the ground state's stored level sum
        e = step.band_sum
        if model.objective == "max":
            e = model.lattice.band_cells * model.max_level - e
        return e.astype(jnp.int64) * 2**s
    k = model.grid[0]
    t_level = model.temperature * 2.0**k
    log_z = step.band.log_z.astype(jnp.float64)
    g = t_level * (log_paths(model) - log_z) - float(shift)
    top = _free_energy_bound(model) * 2**s
    return jnp.clip(jnp.rint(g * 2.0**s), 0, top).astype(jnp.int64)


def free_energy_value(raw: int, count: int, model) -> float:
    """-T ln Z / L (+T ln Z / L with "max") in density units from the summed G 2**s:
    sign (G + a n - T ln M) / (2**k L), formed in fractions and rounded once."""
    s, shift, t_ln_m, sign = free_energy_form(model)
    mean = Fraction(raw, count * 2**s)
    return float(sign * (mean + shift - t_ln_m) / (2 ** model.grid[0] * model.lattice.length))


THERMAL = (
    Observable(
        "band_energy_excess",
        "the shear band's summed density minus the minimal path's (the ground state of the "
        "same field), per band cell: 0 at temperature 0, the thermal excess at T > 0 (the "
        "maximal path's minus the band's when maximising)",
        "1",
        "none (finite temperature)",
        record="energy_excess",
        compute=_energy_excess,
        value=per_band_cell_density,
        bound=lambda model: model.lattice.band_cells * model.max_level,
    ),
    Observable(
        "free_energy",
        "free energy of the field per column, -T ln Z / L, Z the sum over the spanning "
        "directed paths of exp(-E / T) (E: a path's summed density): the minimal path's "
        "summed density per column at T = 0 (with objective max, +T ln Z / L, Z the sum of "
        "exp(+E / T): the maximal path's at T = 0)",
        "1",
        "none (finite temperature)",
        record="free_energy_fixed",
        compute=_free_energy,
        value=free_energy_value,
        bound=lambda model: _free_energy_bound(model) * 2 ** free_energy_bits(model),
    ),
)
BUILTIN = BUILTIN + AGING + THERMAL
NAMES = tuple(o.name for o in BUILTIN)  # the built-in observables
DEFAULT = ("mean_density", "hamming_distance", "band_density")  # the paper's figures

# The registry, in canonical order (the order of registration), and its read-only view:
# names are resolved to definitions here, at the edges (a scene's TOML, jaxshear.model);
# a model then holds the definitions themselves.
_REGISTRY: dict[str, Observable] = {o.name: o for o in BUILTIN}
OBSERVABLES = types.MappingProxyType(_REGISTRY)
_SEEN: dict[str, Observable] = dict(_REGISTRY)  # every definition a name has had


def names() -> tuple[str, ...]:
    """The registered observables in canonical order."""
    return tuple(_REGISTRY)


def carry_list(observables) -> tuple[Carry, ...]:
    """The carries the observables read, in the order they first name them; two carries
    under one name must be one definition (their leaves name the checkpoint's arrays)."""
    out: dict[str, Carry] = {}
    for o in observables:
        for c in o.carries:
            if not isinstance(c, Carry):
                raise TypeError(
                    f"observable {o.name}: carries must be Carry definitions, got {c!r}"
                )
            if out.setdefault(c.name, c) is not c:
                raise ValueError(
                    f"observables: two carries are named {c.name!r} (one read by {o.name}); "
                    "a carry's name must be unique"
                )
    return tuple(out.values())


def register(observable: Observable) -> None:
    """Add an observable (its carries are part of it): from now on scenes and
    :func:`jaxshear.model` know its name. Its name and its record must not be registered;
    a name registered before with another definition (and unregistered since) is taken
    with a warning: models made before keep the definition they were made with."""
    if not isinstance(observable, Observable):
        raise TypeError(f"register: expected an Observable, got {type(observable).__name__}")
    if observable.name in _REGISTRY:
        raise ValueError(f"register: observable {observable.name!r} is already registered")
    if observable.record in {o.record for o in _REGISTRY.values()}:
        raise ValueError(f"register: record {observable.record!r} is already registered")
    carry_list((*_REGISTRY.values(), observable))  # carry names stay unique
    before = _SEEN.get(observable.name)
    if before is not None and before != observable:
        warnings.warn(
            f"register: {observable.name!r} was registered before with another definition; "
            "models made before keep theirs, new ones get this one",
            UserWarning,
            stacklevel=2,
        )
    _SEEN[observable.name] = observable
    _REGISTRY[observable.name] = observable


def unregister(name: str) -> None:
    """Remove an observable registered with :func:`register` (the built-in ones stay)."""
    if name in NAMES:
        raise ValueError(f"unregister: {name!r} is built in")
    _REGISTRY.pop(name)


@contextlib.contextmanager
def registered(observable: Observable):
    """The observable registered for the duration of a ``with`` block."""
    register(observable)
    try:
        yield observable
    finally:
        unregister(observable.name)


def resolve(requested, lattice=None) -> tuple[Observable, ...]:
    """The definitions of the requested observables (names, looked up in the registry, or
    :class:`Observable` definitions) in canonical order: the registry's order, then
    definitions not registered in the order given. Checks that none repeats, that each
    is defined on ``lattice`` (if given) and that two observables do not give one
    dimension different coordinates."""
    if isinstance(requested, str | Observable):
        requested = (requested,)
    requested = tuple(requested)
    known = names()
    found = []
    for i, n in enumerate(requested):
        if isinstance(n, Observable):
            found.append(n)
        elif isinstance(n, str) and n in _REGISTRY:
            found.append(_REGISTRY[n])
        elif isinstance(n, str):
            raise ValueError(f"observables: unknown observable {n!r}; known: {known}")
        else:
            raise ValueError(
                f"observables[{i}] must be an observable's name or an Observable, got {n!r}"
            )
    listed = [o.name for o in found]
    if len(set(listed)) != len(listed):
        raise ValueError(f"observables must not repeat, got {tuple(listed)}")
    order = {name: i for i, name in enumerate(known)}
    found.sort(key=lambda o: (order.get(o.name, len(order)), listed.index(o.name)))
    if lattice is not None:
        undefined = [o.name for o in found if lattice.kind not in o.lattices]
        if undefined:
            verb = "is" if len(undefined) == 1 else "are"
            where = sorted({k for o in found if o.name in undefined for k in o.lattices})
            why = (
                "its rows are not periodic steps"
                if lattice.kind == "hierarchical"
                else f"defined on: {', '.join(where)}"
            )
            raise ValueError(
                f"observables: {' and '.join(undefined)} {verb} not defined on the "
                f"{lattice.kind} lattice ({why})"
            )
    dims: dict[str, Dim] = {}
    for o in found:
        if callable(o.dims):
            continue  # set by the model (checked where the model is made)
        for d in o.dims:
            if dims.setdefault(d.name, d).values != d.values:
                raise ValueError(
                    f"observables: {o.name} gives dimension {d.name!r} the coordinates "
                    f"{d.values}, another observable {dims[d.name].values}"
                )
    carry_list(found)
    return tuple(found)


def check_observables(requested, lattice=None) -> tuple[str, ...]:
    """Validated observable names in canonical order (see :func:`resolve`)."""
    return tuple(o.name for o in resolve(requested, lattice))


def to_value(obs: Observable, raw_sum, count, model) -> np.ndarray:
    """Mean over ``count`` steps of the observable ``obs`` of ``model`` from its summed raw
    record (float64).

    raw_sum: integer sums over the steps of the record, (sample, point, *dims) (any array
    of ints, Python ints included), with a last axis of moments for an observable that has
    them (its value reduces them); count: number of steps (>= 1), a scalar or one per
    point. Each ratio is formed in Python integers and rounded once, so it is exact to the
    last bit whatever the size.
    """
    value = obs.value
    raw = np.asarray(raw_sum, dtype=object)
    shape = raw.shape[:-1] if obs.moments else raw.shape
    counts = np.asarray(count, dtype=object)
    if counts.ndim == 1:  # one per point: axis 1 of raw
        counts = counts.reshape((1, -1) + (1,) * (len(shape) - 2))
    counts = np.broadcast_to(counts, shape)
    if obs.moments:
        out = np.empty(shape, dtype=np.float64)
        for idx in np.ndindex(*shape):
            out[idx] = value(tuple(int(v) for v in raw[idx]), int(counts[idx]), model)
        return out
    ratio = np.frompyfunc(lambda r, c: value(int(r), int(c), model), 2, 1)
    return ratio(raw, counts).astype(np.float64)
