"""The model: everything that fixes the shapes and the code of the compiled step (the
lattice, the arithmetic, the observables' definitions, the laws, the objective and ends,
the waiting times, the temperature, the refresh rule), validated once, and its value map
(stored numbers <-> levels <-> densities). The step itself: :mod:`jaxshear.dynamics.timestep`.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools

import jax.numpy as jnp
import numpy as np

from jaxshear.bands import solvers, transfer
from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.distributions import UNIFORM, Family
from jaxshear.core.lattice import Lattice, check_ends
from jaxshear.dynamics import observables, refresh
from jaxshear.dynamics.observables import DEFAULT, Observable

OBJECTIVES = ("min", "max")
CHOICE = transfer.CHOICE_DTYPE


@dataclasses.dataclass(frozen=True)
class Model:
    """Everything that fixes shapes and code of the compiled step (hashable, static).

    initial, refresh: the distributions of the initial and the fresh densities
    (:mod:`jaxshear.core.distributions`); they must share one fixed-point grid.
    objective: "min" (the band minimises the summed density: the model) or "max" (the
    maximising problem, e.g. last-passage percolation).
    start_row, end_row: None (free end) or the row the band must start (x = 0) / end
    (x = L - 1) in: point-to-line with start_row only, point-to-point with both.
    refresh_width: the refresh rule (:mod:`jaxshear.dynamics.refresh`): 0, the band's cells (the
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
        on the hierarchical lattice), T > 0 the Gibbs band (the rules of
        :mod:`jaxshear.dynamics.finders`)."""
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

    def describe(self) -> dict:
        """Every parameter of the model by name, in plain values (lists, dicts, numbers,
        strings), from its fields: the one description of a model that results and files
        give, so that a new parameter is described without another edit. The lattice gives
        its kind, disorder, length and width (and b, s on the hierarchical lattice), the
        arithmetic its mode and bits, the observables their names; ``path_dtype`` is the
        dtype of the sweep's sums."""
        out: dict = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Lattice):
                out |= {"lattice": v.kind, "disorder": v.disorder}
                out |= {"length": v.length, "width": v.width}
                if v.is_hierarchical:
                    out |= {"branches": v.branches, "segments": v.segments}
            elif isinstance(v, Arithmetic):
                out |= {"arithmetic": v.mode, "bits": v.bits}
            elif f.name == "observables":
                out[f.name] = list(self.names)
            elif isinstance(v, Family):
                out[f.name] = v.to_dict()
            elif isinstance(v, tuple):
                out[f.name] = list(v)
            else:
                out[f.name] = v
        out["path_dtype"] = np.dtype(self.dtype).name
        return out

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
        fixed start: :func:`jaxshear.bands.transfer.start_sentinel`)."""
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

    @property
    def ends(self) -> tuple[int | None, int | None]:
        """The compact sites of the fixed start (column 0) and end (column L - 1), None
        where free."""
        lat = self.lattice
        start = None if self.start_row is None else lat.compact_site(0, self.start_row)
        end = None if self.end_row is None else lat.compact_site(lat.length - 1, self.end_row)
        return start, end

    def solve(self, field, cells: bool = False):
        """The minimal band of one stored field under the model's end conditions, by the
        solver of the lattice's geometry (:mod:`jaxshear.bands.solvers`; ``cells``: with
        the band's stored numbers, ``Band.cells``)."""
        lat = self.lattice
        start, end = self.ends
        inf = None
        if start is not None:  # stored numbers in [0, max_level]
            exact = self.arithmetic.exact
            inf = transfer.start_sentinel(lat.band_cells, 0, self.max_level, exact)
        return solvers.solver(lat).ground(lat, field, start, end, inf, cells)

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

    @property
    def zone(self) -> refresh.Zone:
        """The refresh rule: the cells refreshed after each step's band is found."""
        return refresh.Zone(self.refresh_width)

    @property
    def refreshed_fraction(self) -> float:
        """The fraction of the lattice's cells refreshed per step (the homogeneous null
        models' f: :func:`jaxshear.analysis.homogeneous_age_distribution`)."""
        return self.zone.fraction(self.lattice)

    # --- what the observables need (their definitions: jaxshear.dynamics.observables) ----------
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
    def step_record_width(self) -> int:
        """Integers the time step records per sample and step (those of the observables
        computed at the grid points only are measured by the host instead)."""
        return sum(o.width_of(self) for o in self.observables if not o.at_points)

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
