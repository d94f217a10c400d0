"""The framework of an observable: what one step gives it (:class:`Step`), the state it
carries (:class:`Carry`), its extra dimensions (:class:`Dim`), its figure panel
(:class:`Panel`), the variables derived from it (:class:`Derived`) and its definition
(:class:`Observable`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable


class Step:
    """What one step gives the observables and carries to compute from (inside the traced
    step, for one sample): the model, the carried leaves of the state before the step
    (``carry``, a dict), the band B_t (``band``: a :class:`jaxshear.bands.transfer.Band`, rows
    ``j`` and steps ``k``), its level sum ``band_sum`` (int64), the step ``t`` (None where
    no step is being taken), for the updates of the carries after the refresh, the band's
    fresh levels ``new_levels`` of the refreshed cells (the band's first; None while
    measuring) with ``old_sum``, their level sum before the refresh (the band's unless the
    refresh zone is wider: :mod:`jaxshear.dynamics.refresh`), and the stored field ``field``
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
    Their bytes come from the shapes ``init`` traces to (:mod:`jaxshear.ensemble.memory`). Leaf
    names are unique over all carries (they name the checkpoint's arrays ``state.<leaf>``).
    write(model, leaves, index, t, new_levels) -> leaves: for carries with field-shaped
    leaves, their update at the refreshed cells at step t (the band's, and the refresh
    zone's beside it: :mod:`jaxshear.dynamics.refresh`), at batch level (``leaves``: the
    batch's, sample axis first, after ``update``; ``index``: one integer array per axis of
    a sample's field, sample indices first, each (samples, cells); ``new_levels``: the
    refreshed cells' fresh integer levels, (samples, cells)), written without a scatter
    (:func:`jaxshear.core.cells.write`), which would keep XLA from compiling the steps of a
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
    """Where and how an observable is drawn (:mod:`jaxshear.files.plots`).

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
    lattices: the lattices it is defined on (None: every lattice, a new one too).
    check(lattice): None, or a function that raises ValueError, in one line naming the
    rule, for a lattice it is not defined on beyond its kind (disorder, width).
    bound(model): an upper bound of one step's record (None: the cells times the larger
    of the top level and the width).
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
    lattices: tuple[str, ...] | None = None
    check: Callable | None = None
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
