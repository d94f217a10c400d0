"""The model and its time step, defined once for a batch of samples. A step: find the band
B_t, record the requested observables, refresh B_t. State is carried only for what the
observables ask for (their carries in :mod:`jaxshear.observables`: the running total only
for mean_density, the previous band only for hamming_distance or band_jump). Conventions:
docs/model.md ("Time and observables"); only what is asked: docs/scenes.md.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear import cells, hierarchical, observables, refresh, rng, thermal, transfer
from jaxshear.arithmetic import Arithmetic
from jaxshear.distributions import UNIFORM, Family
from jaxshear.lattice import Lattice, check_ends
from jaxshear.observables import DEFAULT, Observable, Step

OBJECTIVES = ("min", "max")
CHOICE = transfer.CHOICE_DTYPE


@dataclasses.dataclass(frozen=True)
class Model:
    """Everything that fixes shapes and code of the compiled step (hashable, static).

    initial, refresh: the distributions of the initial and the fresh densities
    (:mod:`jaxshear.distributions`); they must share one fixed-point grid.
    objective: "min" (the band minimises the summed density: the model) or "max" (the
    maximising problem, e.g. last-passage percolation).
    start_row, end_row: None (free end) or the row the band must start (x = 0) / end
    (x = L - 1) in: point-to-line with start_row only, point-to-point with both.
    refresh_width: the refresh rule (:mod:`jaxshear.refresh`): 0, the band's cells (the
    paper); w > 0, also the w sites on either side of the band's site in each column.
    """

    lattice: Lattice
    arithmetic: Arithmetic = dataclasses.field(default_factory=Arithmetic)
    observables: tuple[Observable, ...] = DEFAULT
    initial: Family = UNIFORM
    refresh: Family = UNIFORM
    objective: str = "min"
    start_row: int | None = None
    end_row: int | None = None
    waiting_times: tuple[int, ...] = ()
    temperature: float = 0.0
    refresh_width: int = 0

    def __post_init__(self) -> None:
        lat, arith = self.lattice, self.arithmetic
        object.__setattr__(self, "temperature", self._checked_temperature())
        object.__setattr__(self, "observables", observables.resolve(self.observables, lat))
        object.__setattr__(self, "waiting_times", self._checked_waiting_times())
        if isinstance(self.refresh_width, np.integer):
            object.__setattr__(self, "refresh_width", int(self.refresh_width))
        self.zone.check(lat)
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")
        if self.initial.grid(arith.bits) != self.refresh.grid(arith.bits):
            raise ValueError(
                f"initial ({self.initial.name}) and refresh ({self.refresh.name}) distributions "
                f"must share one fixed-point grid: {self.initial.grid(arith.bits)} against "
                f"{self.refresh.grid(arith.bits)} (bits, offset)"
            )
        check_ends(lat, self.start_row, self.end_row)
        if not self.arithmetic.exact:
            limit = self.arithmetic.exact_integers
            if 2 * self.max_level + 1 >= limit:
                raise ValueError(
                    f"the {self.refresh.name} levels up to {self.max_level} are not exact in "
                    f"{self.arithmetic.mode}: use exact arithmetic or fewer bits"
                )
        arith.check_size(lat.n_cells, self.max_level, self._top_law())

    def _checked_temperature(self) -> float:
        """T >= 0: 0 is the minimal band (the exact min-plus engine, the exact recursion
        on the hierarchical lattice), T > 0 the Gibbs band (:mod:`jaxshear.thermal`,
        :class:`GibbsRecursion`)."""
        t = self.temperature
        if isinstance(t, bool) or not isinstance(t, int | float | np.integer | np.floating):
            raise ValueError(f"temperature must be a real number >= 0, got {t!r}")
        t = float(t)
        if not (np.isfinite(t) and t >= 0):
            raise ValueError(f"temperature must be finite and >= 0, got {self.temperature!r}")
        return t

    def _checked_waiting_times(self) -> tuple[int, ...]:
        tw = self.waiting_times
        if isinstance(tw, int | np.integer) and not isinstance(tw, bool):
            tw = (tw,)
        tw = tuple(tw)
        for i, v in enumerate(tw):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                raise ValueError(f"waiting_times[{i}] must be an integer >= 0, got {v!r}")
        tw = tuple(int(v) for v in tw)
        if any(b <= a for a, b in itertools.pairwise(tw)):
            raise ValueError(f"waiting_times must increase strictly, got {list(tw)}")
        needs = [o.name for o in self.observables if o.waiting_times]
        if needs and not tw:
            raise ValueError(f"{', '.join(needs)} need waiting times (waiting_times is empty)")
        if tw and not needs:
            return ()  # no observable reads them: the same model as without
        return tw

    def __hash__(self) -> int:
        """The hash of the fields, computed once (a model keys the kernel caches and the
        values' cached forms, looked up per recorded entry); not pickled, since a string's
        hash differs between processes."""
        h = self.__dict__.get("_hash")
        if h is None:
            h = hash(tuple(getattr(self, f.name) for f in dataclasses.fields(self)))
            self.__dict__["_hash"] = h
        return h

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "_hash"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    # --- the value map: stored numbers <-> levels <-> densities ---------------------------
    @functools.cached_property
    def grid(self) -> tuple[int, int]:
        """(k, 2c): a level m stands for the density (m + c) / 2**k."""
        k, c = self.refresh.grid(self.arithmetic.bits)
        return k, int(2 * c)

    @functools.cached_property
    def max_level(self) -> int:
        bits = self.arithmetic.bits
        return max(self.initial.max_level(bits), self.refresh.max_level(bits))

    def _top_law(self) -> str | None:
        """The parameter that sets the largest level, when it is not the bit depth alone
        (a cap, or the largest tabulated value), for messages."""
        bits = self.arithmetic.bits
        for where, fam in (("initial", self.initial), ("refresh", self.refresh)):
            if fam.max_level(bits) == self.max_level and self.max_level != 2**bits - 1:
                if "cap" in fam.p:
                    return f"{where}.cap = {fam.p['cap']!r} ({fam.name})"
                if "values" in fam.p:
                    return f"{where}.values (largest {max(fam.p['values'])!r}, {fam.name})"
        return None

    @property
    def fixed_start(self) -> bool:
        return self.start_row is not None

    @property
    def max_path(self) -> int:
        """Largest number the sweep can form (with the start sentinel's headroom at a
        fixed start: :func:`jaxshear.transfer.start_sentinel`)."""
        return transfer.largest_sum(self.lattice.band_cells, 0, self.max_level, self.fixed_start)

    @property
    def dtype(self):
        return self.arithmetic.path_dtype(self.max_path)

    def draw(self, words, purpose: str):
        """Levels m (int64) of canonical words for the "initial" or "refresh" draws."""
        fam = self.initial if purpose == "initial" else self.refresh
        return fam.levels(words, self.arithmetic.bits)

    def encode(self, levels, dtype=None):
        """Stored numbers of levels: the level, or max_level - level when maximising, in
        exact mode; the density (negated when maximising) in float modes."""
        dtype = self.dtype if dtype is None else dtype
        k, c2 = self.grid
        if self.arithmetic.exact:
            lv = self.max_level - levels if self.objective == "max" else levels
            return lv.astype(dtype)
        value = (levels.astype(dtype) * 2 + c2) * jnp.asarray(2.0 ** -(k + 1), dtype)
        return -value if self.objective == "max" else value

    def decode(self, stored):
        """Levels m (int64) of stored numbers (exact in every mode; NumPy or JAX)."""
        xp = np if isinstance(stored, np.ndarray) else jnp
        k, c2 = self.grid
        if self.arithmetic.exact:
            lv = stored.astype(xp.int64)
            return self.max_level - lv if self.objective == "max" else lv
        v = -stored if self.objective == "max" else stored
        return xp.floor(v * (2.0**k) - c2 / 2 + 0.25).astype(xp.int64)

    def values_of(self, levels) -> np.ndarray:
        """Densities (float64) of integer levels (NumPy)."""
        k, c2 = self.grid
        return (2 * np.asarray(levels, dtype=np.float64) + c2) * 2.0 ** -(k + 1)

    def levels_of(self, values) -> np.ndarray:
        """Levels of given densities: each value to its grid point (the k-bit bin of the
        uniform law, the nearest grid value otherwise)."""
        k, c2 = self.grid
        v = np.asarray(values, dtype=np.float64) * 2.0**k
        return (np.floor(v) if c2 else np.rint(v)).astype(np.int64)

    def solve(self, field, cells: bool = False):
        """The band of one stored field under the model's end conditions (``cells``: with
        the band's stored numbers, ``Band.cells``)."""
        lat = self.lattice
        start = end = inf = None
        if self.start_row is not None:
            start = lat.compact_site(0, self.start_row)
            exact = self.arithmetic.exact  # stored numbers in [0, max_level]
            inf = transfer.start_sentinel(lat.band_cells, 0, self.max_level, exact)
        if self.end_row is not None:
            end = lat.compact_site(lat.length - 1, self.end_row)
        return transfer.solve(lat, field, start, end, inf, cells)

    @property
    def transcendentals(self) -> tuple[str, ...]:
        """The float transcendental functions the step evaluates, in words (empty: integer
        and min-plus arithmetic only). The reproducibility contract (docs/randomness.md):
        without them a trajectory's bits depend on (seed, sample) only, on every machine;
        the Gibbs band's exp and log (T > 0) give bits that also depend on the instruction
        set XLA compiles for and the jaxlib version; the float64 log of the exponential
        and geometric laws, floored to a level, measured the same on every ISA tried."""
        out = []
        if self.temperature > 0:
            dt = "float32" if self.thermal_dtype == jnp.float32 else "float64"
            out.append(f"{dt} exp and log of the Gibbs band (T > 0)")
        for law in dict.fromkeys((self.initial.name, self.refresh.name)):
            if law in ("exponential", "geometric"):
                out.append(f"float64 log of the {law} law")
        return tuple(out)

    @property
    def isa_dependent(self) -> bool:
        """Whether the bits of a trajectory depend on the ISA XLA compiles for (and the
        jaxlib version): the Gibbs band at T > 0 (see :attr:`transcendentals`)."""
        return self.temperature > 0

    @property
    def thermal_dtype(self):
        """The dtype of the Gibbs band's free energies: float32 in float32 mode, float64
        otherwise (exact mode: the densities of the exact levels, in float64)."""
        return jnp.float32 if self.arithmetic.mode == "float32" else jnp.float64

    def thermal_cost(self, field):
        """The costs whose Gibbs measure exp(-cost / T) draws the band: the densities
        (negated when maximising, so that "max" draws exp(+E / T)). In the float modes the
        stored numbers themselves; in exact mode the densities of the levels."""
        if not self.arithmetic.exact:
            return field
        k, c2 = self.grid
        dt = self.thermal_dtype
        value = (self.decode(field).astype(dt) * 2 + c2) * jnp.asarray(2.0 ** -(k + 1), dt)
        return -value if self.objective == "max" else value

    def sample(self, field, key, t):
        """The Gibbs band (T > 0) of one stored field at step t: the forward scan of free
        energies and a backward sampling with the words of (key, t)
        (:func:`jaxshear.rng.thermal_words`). Its ``energy`` and ``cells`` are those of
        the stored numbers (as :meth:`solve` gives them), so every observable reads it as
        it reads the minimal band."""
        lat = self.lattice
        start = None if self.start_row is None else lat.compact_site(0, self.start_row)
        end = None if self.end_row is None else lat.compact_site(lat.length - 1, self.end_row)
        cost = self.thermal_cost(field)
        fronts = thermal.free_energy_fronts(lat, cost, self.temperature, start)
        words = rng.thermal_words(key, t, lat.length)
        u = thermal.uniforms_of(words, cost.dtype)
        band = thermal.sample_band(lat, cost, fronts, self.temperature, u, end)
        stored = field[lat.band_index(band.j, band.k)]
        energy = jnp.sum(stored.astype(self.dtype))
        log_z = thermal.log_partition(fronts, self.temperature, end)
        k = band.k.astype(CHOICE)
        return transfer.Band(j=band.j, k=k, energy=energy, cells=stored, log_z=log_z)

    @property
    def zone(self) -> refresh.Zone:
        """The refresh rule: the cells refreshed after each step's band is found."""
        return refresh.Zone(self.refresh_width)

    @property
    def refreshed_fraction(self) -> float:
        """The fraction of the lattice's cells refreshed per step (the homogeneous null
        models' f: :func:`jaxshear.analysis.homogeneous_age_distribution`)."""
        return self.zone.fraction(self.lattice)

    # --- what the observables need (their definitions: jaxshear.observables) ----------
    @property
    def names(self) -> tuple[str, ...]:
        """The names of the model's observables, in canonical order."""
        return tuple(o.name for o in self.observables)

    def observable(self, name: str) -> Observable:
        """The model's definition of the observable ``name``."""
        for o in self.observables:
            if o.name == name:
                return o
        raise KeyError(f"the model has no observable {name!r}; it has {self.names}")

    @property
    def records(self) -> tuple[str, ...]:
        return tuple(o.record for o in self.observables)

    @property
    def record_shapes(self) -> dict[str, tuple[int, ...]]:
        """Extra dimensions of each record's entry per step (an observable's moments last)."""
        return {o.record: o.record_shape_of(self) for o in self.observables}

    @property
    def missing_records(self) -> tuple[str, ...]:
        """The records with no value at t = 0 (they compare with the previous band)."""
        return tuple(o.record for o in self.observables if o.missing_at_zero)

    @property
    def point_records(self) -> tuple[str, ...]:
        """The records of the observables computed at the recorded grid points only."""
        return tuple(o.record for o in self.observables if o.at_points)

    @property
    def record_width(self) -> int:
        """Integers recorded per sample and step, over all records."""
        return sum(o.width_of(self) for o in self.observables)

    @property
    def value_width(self) -> int:
        """Values per sample and grid point, over all observables (a record's moments
        reduce to one value)."""
        return sum(o.value_width_of(self) for o in self.observables)

    @property
    def carries(self) -> tuple[observables.Carry, ...]:
        """The carries the model's observables read (each once)."""
        return observables.carry_list(self.observables)

    @property
    def max_record(self) -> int:
        """An upper bound of any single record of one step."""
        lat = self.lattice
        bounds = [lat.n_cells * max(self.max_level, lat.width)]
        bounds += [o.bound(self) for o in self.observables if o.bound is not None]
        return max(bounds)


class State(NamedTuple):
    """State of one sample.

    field: internal-layout densities in ``model.dtype`` (levels m in exact mode).
    carry: the leaves the observables' carries need, by name (none if they need none):
    ``total``, the int64 sum of the levels m over every cell (for ``mean_density``);
    ``prev_j`` (L,) int32 and ``prev_k`` (L - 1,) int8, the previous band (for
    ``hamming_distance`` and ``band_jump``).
    pyramid: the hierarchical lattice's block costs and choices (derived from the field,
    kept up to date incrementally; see :mod:`jaxshear.hierarchical`), else None.
    """

    field: jax.Array
    carry: dict
    pyramid: hierarchical.Pyramid | None = None


def _geometry(lat: Lattice):
    return lat.generations, lat.segments, lat.branches


# --- how a lattice finds its band: one interface, two implementations ------------------
class Sweep:
    """The square and tilted lattices: each step's band comes from the transfer-matrix
    sweep and backtrack of the field (:mod:`jaxshear.transfer`); nothing is derived from
    the field. In a batch the sample axis of the field is axis 1, (L, B, Wc) for sites and
    (L - 1, B, S, Wc) for bonds, so that the column scan of the vmapped per-sample sweep
    slices its input without a transpose."""

    field_axis = 1

    def derive(self, model, state):
        return state

    def find(self, model, state, key=None, t=None):
        band = model.solve(state.field, cells=not model.arithmetic.exact)
        return band, band.cells

    def band_levels(self, model, state, cells, index):
        """The band's levels (float modes) from its cells as the backtrack read them, not
        by a gather of the field: a read of the field beside its in-place refresh made
        XLA copy the whole field twice every step (seen in the compiled chunk)."""
        return model.decode(cells)

    def refresh(self, model, state, found, index, new_levels):
        return state._replace(field=refresh_field(model, state.field, index, new_levels))


class Recursion:
    """The hierarchical lattice: the band comes from the block pyramid (the cost of every
    block, derived from the field, :mod:`jaxshear.hierarchical`), which is updated
    incrementally along the band's blocks after the refresh. Sample axis 0.

    The refreshed bonds and blocks are written one at a time by loops of
    dynamic_update_slice (:func:`jaxshear.cells.write`), not by scatters: a
    scatter keeps XLA:CPU from compiling a chunk's loop into one function (small while
    loop hoisting), and where the byte threshold of that hoisting admits the chunk
    (:mod:`jaxshear.devices`) a step runs about 2x faster (docs/hierarchical-cost.md)."""

    field_axis = 0

    def derive(self, model, state):
        pyramid = hierarchical.full_recursion(state.field, *_geometry(model.lattice))
        return state._replace(pyramid=pyramid)

    def find(self, model, state, key=None, t=None):
        blocks = hierarchical.band_blocks(state.pyramid, state.field, *_geometry(model.lattice))
        return transfer.Band(j=blocks.rows, k=None, energy=blocks.energy), blocks

    def band_levels(self, model, state, blocks, index):
        """The band's levels (float modes) from the bond tiles the band read, not from the
        field: a read of the field that its refresh does not depend on makes XLA copy the
        whole field every step (seen in the compiled chunk)."""
        s = model.lattice.segments
        tiles = blocks.tiles  # (B, s**(n-1), s, b)
        branch = jnp.repeat(blocks.choice[-1], s, axis=1).reshape(*tiles.shape[:3], 1)
        cells = jnp.take_along_axis(tiles, branch, axis=3)
        return model.decode(cells.reshape(tiles.shape[0], -1))

    def refresh(self, model, state, blocks, index, new_levels):
        new = model.encode(new_levels, state.field.dtype)  # (B, N)
        geometry = _geometry(model.lattice)
        where, values = jax.vmap(lambda bl, v: hierarchical.changes(bl, v, *geometry))(blocks, new)
        samples = jnp.broadcast_to(jnp.arange(where.shape[0])[:, None], where.shape)
        return state._replace(
            field=cells.write(state.field, index, new),
            pyramid=hierarchical.Pyramid(
                costs=cells.write(state.pyramid.costs, (samples, where), values)
            ),
        )


class Gibbs(Sweep):
    """The square and tilted lattices at T > 0: each step's band is drawn from the Gibbs
    measure of the field (:meth:`Model.sample`, with the words of the sample's key and
    the step), everything else as :class:`Sweep`."""

    def find(self, model, state, key=None, t=None):
        if key is None or t is None:
            raise ValueError("the Gibbs band (temperature > 0) needs the sample's key and t")
        band = model.sample(state.field, key, t)
        return band, band.cells


class GibbsRecursion(Recursion):
    """The hierarchical lattice at T > 0: every step computes the free energy of every
    block from the field (the recursion of :func:`jaxshear.hierarchical.full_recursion`
    with the log-sum-exp, on the Gibbs weights' costs, :meth:`Model.thermal_cost`, in the
    model's ``thermal_dtype``), and the band draws each of its blocks' branches from the
    weights of their children's windows on its way down
    (:func:`jaxshear.hierarchical.gibbs_draw`, one uniform per block from the words of the
    sample's key and the step). No pyramid is kept across steps: updated incrementally
    along the band as at T = 0, a block's log-sum-exp recomputed alone rounded differently
    from the same block in the full recursion (float32, 3 of 85 blocks one ulp apart after
    30 steps), and a resumed run derives its state from the field, so the band must depend
    on the field alone, bit for bit. The cost per step is then O(cells), as on the square
    lattice at T > 0, against O(b N) for the exact incremental update at T = 0."""

    def derive(self, model, state):
        empty = jnp.zeros((0,), model.thermal_dtype)  # nothing derived is kept
        return state._replace(pyramid=hierarchical.Pyramid(costs=empty))

    def find(self, model, state, key=None, t=None):
        if key is None or t is None:
            raise ValueError("the Gibbs band (temperature > 0) needs the sample's key and t")
        n, s, b = _geometry(model.lattice)
        temperature = model.temperature
        pyramid = hierarchical.full_recursion(model.thermal_cost(state.field), n, s, b, temperature)
        words = rng.thermal_words(key, t, hierarchical.block_count(n, s))
        u = thermal.uniforms_of(words, model.thermal_dtype)
        draw = hierarchical.gibbs_draw(u, temperature, n, s, model.thermal_cost)
        blocks = hierarchical.band_blocks(pyramid, state.field, n, s, b, draw=draw)
        energy = jnp.sum(hierarchical.band_cells(blocks, s, b).astype(model.dtype))
        log_z = -blocks.energy / jnp.asarray(temperature, blocks.energy.dtype)
        return transfer.Band(j=blocks.rows, k=None, energy=energy, log_z=log_z), blocks

    def refresh(self, model, state, blocks, index, new_levels):
        new = model.encode(new_levels, state.field.dtype)  # (B, N)
        return state._replace(field=cells.write(state.field, index, new))


SWEEP, RECURSION, GIBBS, GIBBS_RECURSION = Sweep(), Recursion(), Gibbs(), GibbsRecursion()


def finder(model: Model) -> Sweep | Recursion | Gibbs | GibbsRecursion:
    """How the model's lattice finds its band (at T > 0: draws it)."""
    if model.lattice.is_hierarchical:
        return GIBBS_RECURSION if model.temperature > 0 else RECURSION
    return GIBBS if model.temperature > 0 else SWEEP


def with_pyramid(model: Model, state: State) -> State:
    """The state with what its lattice derives from the field (the hierarchical pyramid;
    nothing on the square and tilted lattices)."""
    return finder(model).derive(model, state)


def state_from_levels(model: Model, levels: jax.Array) -> State:
    """State of a field given as internal-layout integer levels m."""
    carry = {}
    for c in model.carries:
        carry.update(c.init(model, levels))
    return with_pyramid(model, State(field=model.encode(levels), carry=carry))


@functools.lru_cache(maxsize=256)
def state_shape(model: Model) -> State:
    """The shapes and dtypes of one sample's state (``jax.ShapeDtypeStruct`` leaves:
    the field, the pyramid, every carry's leaves), traced from abstract initial levels:
    nothing is allocated (not even the lattice's index maps), so what a carry holds is
    known from its ``init`` alone."""
    with jax.enable_x64(True):
        levels = jax.ShapeDtypeStruct(model.lattice.internal_shape, jnp.int64)
        return jax.eval_shape(lambda lv: state_from_levels(model, lv), levels)


@functools.lru_cache(maxsize=256)
def carries_reading_levels(model: Model) -> tuple[str, ...]:
    """The carries whose initial leaves are computed from the initial levels (the running
    total sums them), not only shaped like them: traced, nothing allocated."""
    out = []
    with jax.enable_x64(True):
        levels = jax.ShapeDtypeStruct(model.lattice.internal_shape, jnp.int64)
        for c in model.carries:
            closed = jax.make_jaxpr(lambda lv, c=c: c.init(model, lv))(levels)
            levels_var = closed.jaxpr.invars[0]
            used = [v for eqn in closed.jaxpr.eqns for v in eqn.invars]
            if any(v is levels_var for v in [*used, *closed.jaxpr.outvars]):
                out.append(c.name)
    return tuple(out)


def initial_state(model: Model, seed, sample) -> State:
    """State with the random initial field of sample ``sample`` (pure in seed, sample)."""
    lat = model.lattice
    words = rng.initial_words(rng.sample_key(seed, sample), lat.public_shape)
    return state_from_levels(model, lat.to_internal(model.draw(words, "initial")))


def band_index(lat: Lattice, band: transfer.Band) -> tuple[jax.Array, ...]:
    """Internal-layout index of the band's cells: (x, j_x) for sites and for the bonds of
    the hierarchical lattice, (x, k, j_{x+1}) for bond position x."""
    return lat.band_index(band.j, band.k)


def find(model: Model, state: State, key=None, t=None):
    """The band B_t of one sample's state: (band, what the lattice needs to update its
    derived state after the refresh: the block rows on the hierarchical lattice). At
    T > 0 it is drawn with the words of the sample's ``key`` and the step ``t``."""
    return finder(model).find(model, state, key, t)


def band_levels(model: Model, field: jax.Array, index) -> jax.Array:
    """Integer levels (int64) of the cells at ``index`` (exact in every mode)."""
    return model.decode(field[index])


def band_sum_of(model: Model, band: transfer.Band, levels) -> jax.Array:
    """Level sum of the band: from its energy in exact mode, else the sum of its
    ``levels``."""
    if model.arithmetic.exact:
        energy = band.energy.astype(jnp.int64)
        if model.objective == "max":  # the sweep summed max_level - m
            return model.lattice.band_cells * model.max_level - energy
        return energy
    return jnp.sum(levels)


def records_of(
    model: Model, state: State, band: transfer.Band, band_sum, t=None, at_points=True
) -> dict:
    """The per-step records of the requested observables for band B_t of ``state`` at
    step ``t`` (each observable's ``compute``). ``at_points=False``: the observables
    computed at the recorded grid points only get zeros (the time step; the host measures
    them at the grid points, :meth:`jaxshear.hostloop._BatchRun.advance`)."""
    step = Step(model, state.carry, band, band_sum, t=t, field=state.field)
    out = {}
    for o in model.observables:
        if o.at_points and not at_points:
            out[o.record] = jnp.zeros(o.record_shape_of(model), jnp.int64)
        else:
            out[o.record] = jnp.asarray(o.compute(step), jnp.int64)
    return out


def measure(model: Model, state: State, t=None, key=None):
    """Find the band of the state's field (at step ``t``; at T > 0 drawn with the
    sample's ``key``: the band the step at t draws). Returns (band, its level sum,
    records)."""
    lat = model.lattice
    band, _ = find(model, state, key, t)
    levels = None
    if not model.arithmetic.exact:
        levels = band_levels(model, state.field, band_index(lat, band))
    band_sum = band_sum_of(model, band, levels)
    return band, band_sum, records_of(model, state, band, band_sum, t)


def draw(model: Model, key, t) -> jax.Array:
    """Levels m of the fresh draws for the refreshed cells at step t (the band's first:
    :meth:`jaxshear.refresh.Zone.words`)."""
    return model.draw(model.zone.words(model.lattice, key, t), "refresh")


def advance(
    model: Model, state: State, band: transfer.Band, band_sum, new_levels, t=None, old_sum=None
) -> State:
    """The state after the refresh at step ``t``, except the field (see
    :func:`refresh_field`): each carry's ``update`` (``new_levels``: the refreshed cells'
    fresh levels; ``old_sum``: their level sum before, the band's ``band_sum`` unless
    the refresh zone is wider than the band)."""
    step = Step(model, state.carry, band, band_sum, new_levels, t, old_sum=old_sum)
    carry = {}
    for c in model.carries:
        carry.update(c.update(step))
    return state._replace(carry=carry)


def refresh_field(model: Model, field: jax.Array, index, new_levels) -> jax.Array:
    """Give the band's cells (``index``: one integer array per field axis, all of one
    shape, from :func:`band_index` or a batch's :func:`_batch_index`) their fresh levels
    (without a scatter: :func:`jaxshear.cells.write`)."""
    return cells.write(field, index, model.encode(new_levels))


# --- the time step, defined once for a batch of samples -----------------------------
# Every leaf of a batched state has the sample axis first, except the field, whose sample
# axis is the lattice's (Sweep.field_axis, Recursion.field_axis). The refresh is written
# at batch level with explicit sample indices: vmap of a per-sample scatter moved the
# sample axis first and transposed the whole field every step (measured: about 2x slower
# per step at N = 256, 64 samples); it is a loop of one-cell updates (refresh_field).
FIELD_AXIS = Sweep.field_axis


def field_axis(model: Model) -> int:
    """Sample axis of a batch's field: 1 on the square and tilted lattices, 0 on the
    hierarchical lattice."""
    return finder(model).field_axis


def batch_axes(model: Model, state: State) -> State:
    """vmap axes of a batched state (None for the leaves the model does not carry)."""
    return State(
        field=field_axis(model),
        carry=dict.fromkeys(state.carry, 0),
        pyramid=None if state.pyramid is None else 0,
    )


def _batch_index(index, axis: int):
    """Per-sample band indices, each (B, cells), as an index into the batched field whose
    sample axis is ``axis``."""
    rows = jnp.broadcast_to(jnp.arange(index[0].shape[0])[:, None], index[0].shape)
    return (*index[:axis], rows, *index[axis:])


def step_batch(model: Model, state: State, keys, t) -> tuple[State, dict]:
    """One time step at time t of every sample of a batch (``keys``: one per sample): find
    each sample's band B_t, record the requested observables, refresh B_t's cells. This is
    the one definition of the dynamics, for every lattice; :func:`step` runs it on a batch
    of one."""
    lat, how, zone = model.lattice, finder(model), model.zone
    axes = batch_axes(model, state)
    band, found = jax.vmap(lambda st, k: how.find(model, st, k, t), in_axes=(axes, 0))(state, keys)
    refreshed = jax.vmap(lambda b: zone.index(lat, b))(band)  # the band's cells first
    index = _batch_index(refreshed, how.field_axis)
    new_levels = jax.vmap(lambda k: draw(model, k, t))(keys)  # (B, refreshed cells)
    levels = None  # the old levels of the band's cells: float modes need them (exact mode
    if not model.arithmetic.exact:  # has their sum in the band's energy)
        levels = how.band_levels(model, state, found, index)  # (B, cells)
    band_sum = jax.vmap(lambda b, lv: band_sum_of(model, b, lv))(band, levels)
    old_sum = band_sum  # the refreshed cells' level sum before the refresh
    if zone.width:  # and the zone's cells beside the band
        beside = tuple(i[:, lat.band_cells :] for i in index)
        old_sum = band_sum + jnp.sum(model.decode(state.field[beside]), axis=1)
    records = jax.vmap(
        lambda st, b, s: records_of(model, st, b, s, t, at_points=False), in_axes=(axes, 0, 0)
    )(state, band, band_sum)
    new = jax.vmap(
        lambda st, b, s, lv, o: advance(model, st, b, s, lv, t, o),
        in_axes=(axes, 0, 0, 0, 0),
        out_axes=axes,
    )(state, band, band_sum, new_levels, old_sum)
    written = [c for c in model.carries if c.write is not None]
    if written:  # carries with field-shaped leaves, at the refreshed cells (batch level)
        at = _batch_index(refreshed, 0)
        carry = dict(new.carry)
        for c in written:
            carry.update(c.write(model, carry, at, t, new_levels))
        new = new._replace(carry=carry)
    # the refreshed cells get their fresh levels, and what the lattice derives from the
    # field (the hierarchical pyramid) follows them (at batch level: Recursion)
    new = how.refresh(model, new, found, index, new_levels)
    return new, records


def step(model: Model, state: State, key, t) -> tuple[State, dict]:
    """One time step of one sample: :func:`step_batch` on a batch of one."""
    axes = batch_axes(model, state)

    # the axes are a prefix of the state (one axis for the whole hierarchical pyramid)
    def each(f, axes, tree):
        return jax.tree.map(lambda ax, sub: jax.tree.map(lambda leaf: f(leaf, ax), sub), axes, tree)

    batch = each(jnp.expand_dims, axes, state)
    new, records = step_batch(model, batch, jnp.expand_dims(key, 0), t)
    one = each(jnp.squeeze, batch_axes(model, new), new)
    return one, {k: v[0] for k, v in records.items()}
