"""A scene: one declarative, validated experiment, built in Python or read from TOML.

Every key is optional except the length (steps or t_over_N). An example::

    name = "demo"                 # output defaults to "<name>.nc"
    lattice = "square"            # "square", "tilted" or "hierarchical"
    sizes = [32, 64]              # N: L = W = N
    samples = [64, 16]            # one per size, or one number for all
    t_over_N = 100.0              # run length in units of t/N, or: steps = 3200

    [snapshots]
    t_over_N = [1.0, 10.0]        # or steps = [...]; none by default

Rounding rule, every key, its default and its rule: docs/scenes.md.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import tomllib
from pathlib import Path

import numpy as np

from jaxshear.core import rng
from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.checks import short_repr
from jaxshear.core.distributions import UNIFORM, Family
from jaxshear.core.lattice import LATTICES, MIN_WIDTH, generations, lattice_of
from jaxshear.dynamics import Model
from jaxshear.dynamics import observables as registry
from jaxshear.dynamics.observables import DEFAULT
from jaxshear.dynamics.recording import time_grid

MAX_NAME = 200  # bytes of a scene name: "<name>.nc" and its checkpoint names must fit a file name


class SceneError(ValueError):
    """A scene that breaks a rule; the message names the field, the value and the rule."""


_short = short_repr


def _fail(field: str, rule: str, value) -> None:
    raise SceneError(f"{field} {rule}, got {_short(value)}")


def _int(field, value, minimum=None):
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        _fail(field, "must be an integer", value)
    if minimum is not None and value < minimum:
        _fail(field, f"must be >= {minimum}", value)
    return int(value)


def _number(field, value, minimum=0.0):
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        _fail(field, "must be a number", value)
    if not math.isfinite(value) or value < minimum:
        _fail(field, f"must be a finite number >= {minimum}", value)
    return float(value)


def _str(field, value, choices=None):
    if not isinstance(value, str):
        _fail(field, "must be a string", value)
    if choices is not None and value not in choices:
        _fail(field, f"must be one of {choices}", value)
    return value


def _seq(field, value):
    if isinstance(value, str) or not isinstance(value, list | tuple):
        _fail(field, "must be a list", value)
    return tuple(value)


def steps_of(t_over_n: float, n: int) -> int:
    """The stated rounding rule: round(t_over_N * N), halves up."""
    return math.floor(t_over_n * n + 0.5)


@dataclasses.dataclass(frozen=True)
class Grid:
    """Recording grid: every step up to ``linear_until``, then ``points_per_decade``."""

    linear_until: int = 10
    points_per_decade: int = 10

    def __post_init__(self):
        _int("grid.linear_until", self.linear_until, 0)
        _int("grid.points_per_decade", self.points_per_decade, 1)


@dataclasses.dataclass(frozen=True)
class Snapshots:
    """Density snapshots: at ``steps`` or at ``t_over_N`` values, of ``samples``."""

    steps: tuple[int, ...] = ()
    t_over_N: tuple[float, ...] = ()  # (the physicist's name, as in the paper)
    samples: tuple[int, ...] = (0,)

    def __post_init__(self):
        steps = tuple(
            _int(f"snapshots.steps[{i}]", v, 0)
            for i, v in enumerate(_seq("snapshots.steps", self.steps))
        )
        tn = tuple(
            _number(f"snapshots.t_over_N[{i}]", v)
            for i, v in enumerate(_seq("snapshots.t_over_N", self.t_over_N))
        )
        samples = tuple(
            _int(f"snapshots.samples[{i}]", v, 0)
            for i, v in enumerate(_seq("snapshots.samples", self.samples))
        )
        if steps and tn:
            _fail(
                "snapshots",
                "must give steps or t_over_N, not both",
                {"steps": steps, "t_over_N": tn},
            )
        if len(set(samples)) != len(samples):
            _fail("snapshots.samples", "must not repeat", samples)
        object.__setattr__(self, "steps", steps)
        object.__setattr__(self, "t_over_N", tn)
        object.__setattr__(self, "samples", samples)

    def steps_for(self, n: int) -> tuple[int, ...]:
        return self.steps if self.steps else tuple(steps_of(v, n) for v in self.t_over_N)


@dataclasses.dataclass(frozen=True)
class Aging:
    """The waiting times t_w of the two-time observables (band_overlap): at ``steps`` or
    at ``t_over_N`` values (rounded per size like t_over_N); neither: the default
    (:data:`DEFAULT_WAITING`)."""

    steps: tuple[int, ...] = ()
    t_over_N: tuple[float, ...] = ()

    def __post_init__(self):
        steps = tuple(
            _int(f"aging.steps[{i}]", v, 0) for i, v in enumerate(_seq("aging.steps", self.steps))
        )
        tn = tuple(
            _number(f"aging.t_over_N[{i}]", v)
            for i, v in enumerate(_seq("aging.t_over_N", self.t_over_N))
        )
        if steps and tn:
            _fail(
                "aging", "must give steps or t_over_N, not both", {"steps": steps, "t_over_N": tn}
            )
        for field, values in (("aging.steps", steps), ("aging.t_over_N", tn)):
            if any(b <= a for a, b in itertools.pairwise(values)):
                _fail(field, "must increase strictly", list(values))
        object.__setattr__(self, "steps", steps)
        object.__setattr__(self, "t_over_N", tn)

    def t_over_n(self, shortest: float) -> tuple[float, ...]:
        """The waiting times in units of N (``shortest``: the shortest run in t/N)."""
        if self.t_over_N:
            return self.t_over_N
        return default_waiting(shortest)

    def steps_for(self, n: int, shortest: float) -> tuple[int, ...]:
        if self.steps:
            return self.steps
        return tuple(steps_of(v, n) for v in self.t_over_n(shortest))


WAITING_PER_DECADE = 3
WAITING_FIRST = 0.1  # t_w / N


def default_waiting(shortest: float) -> tuple[float, ...]:
    """The default waiting times in units of N: 0.1, then 3 per decade (10**(k/3)) up to a
    tenth of the shortest run (at least the first)."""
    top = shortest / 10
    out = [WAITING_FIRST]
    k = 1
    while True:
        v = round(WAITING_FIRST * 10 ** (k / WAITING_PER_DECADE), 6)
        if v > top:
            break
        out.append(v)
        k += 1
    return tuple(out)


Distribution = Family  # a named distribution with parameters (jaxshear.core.distributions)


def distribution(field: str, value) -> Family:
    """A Family from a table {"family": name, **parameters} (or a Family)."""
    if isinstance(value, Family):
        return value
    if not isinstance(value, dict):
        _fail(field, "must be a table with a family and its parameters", value)
    params = dict(value)
    name = params.pop("family", "uniform")
    try:
        return Family.make(_str(f"{field}.family", name), where=field, **params)
    except ValueError as e:
        raise SceneError(str(e)) from None


@dataclasses.dataclass(frozen=True)
class Scene:
    """One declarative experiment (see the module docstring for every field)."""

    name: str = "scene"
    lattice: str = "square"
    disorder: str = "site"
    branches: int = 2  # hierarchical lattice only: b parallel branches per bond
    segments: int = 2  # hierarchical lattice only: s bonds in series per branch
    sizes: tuple[int, ...] = (32,)
    samples: int | tuple[int, ...] = 16
    seed: int = 0
    steps: int | tuple[int, ...] | None = None
    t_over_N: float | None = None  # (the physicist's name, as in the paper)
    observables: tuple[str, ...] = DEFAULT
    arithmetic: str = "exact"
    bits: int | None = None
    grid: Grid = dataclasses.field(default_factory=Grid)
    snapshots: Snapshots = dataclasses.field(default_factory=Snapshots)
    aging: Aging = dataclasses.field(default_factory=Aging)
    initial: Family = UNIFORM
    refresh: Family = UNIFORM
    objective: str = "min"  # or "max": the band maximises the summed density
    start_row: int | None = None  # fixed start (point-to-line)
    end_row: int | None = None  # and fixed end (point-to-point)
    temperature: float = 0.0  # T > 0: the band drawn from the Gibbs measure (docs/model.md)
    refresh_width: int = 0  # w > 0: also w sites on either side of the band (docs/model.md)
    output: str | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        name = _str("name", self.name)
        if not name or any(c in name for c in "/\\\0"):
            _fail("name", "must be a non-empty string without path separators", name)
        if len(name.encode()) > MAX_NAME:
            _fail("name", f"must be at most {MAX_NAME} bytes (it names the output file)", name)
        _str("lattice", self.lattice, LATTICES)
        _str("disorder", self.disorder, ("site", "bond"))
        hier = self.lattice == "hierarchical"
        for field in ("branches", "segments"):
            v = _int(field, getattr(self, field), 2)
            if not hier and v != 2:
                _fail(field, "applies to the hierarchical lattice only", v)
        if hier and self.disorder != "bond":
            _fail("disorder", "must be 'bond' on the hierarchical lattice", self.disorder)
        sizes = _seq("sizes", self.sizes)
        if not sizes:
            _fail("sizes", "must hold at least one size", list(sizes))
        for i, n in enumerate(sizes):
            n = _int(f"sizes[{i}]", n)
            if hier:
                if generations(n, self.segments) is None:
                    _fail(
                        f"sizes[{i}]",
                        f"must be a power of segments (s = {self.segments}) "
                        "on the hierarchical lattice",
                        n,
                    )
                continue
            lo = max(MIN_WIDTH[self.lattice], 2)
            if n < lo:
                _fail(f"sizes[{i}]", f"must be >= {lo} on the {self.lattice} lattice", n)
            if self.lattice == "tilted" and n % 2:
                _fail(f"sizes[{i}]", "must be even on the tilted lattice (W even)", n)
        if len(set(sizes)) != len(sizes):
            _fail("sizes", "must not repeat", list(sizes))
        set_(self, "sizes", tuple(int(n) for n in sizes))
        set_(self, "samples", self._per_size("samples", self.samples, 1, self.sizes))
        set_(self, "seed", _int("seed", self.seed, 0))
        if self.seed > rng.MAX_SEED:
            _fail("seed", "must be < 2**63", self.seed)
        if (self.steps is None) == (self.t_over_N is None):
            _fail(
                "steps / t_over_N",
                "exactly one of them must be given",
                {"steps": self.steps, "t_over_N": self.t_over_N},
            )
        if self.steps is not None:
            set_(self, "steps", self._per_size("steps", self.steps, 0, self.sizes))
        else:
            set_(self, "t_over_N", _number("t_over_N", self.t_over_N))
        for n, s in zip(self.sizes, self.steps_per_size, strict=True):
            if s > rng.MAX_STEP:
                _fail("steps", f"must be <= {rng.MAX_STEP} (size {n})", s)
        obs = _seq("observables", self.observables)
        known = registry.names()  # those registered now
        for i, o in enumerate(obs):
            _str(f"observables[{i}]", o, known)
        if len(set(obs)) != len(obs):
            _fail("observables", "must not repeat", list(obs))
        set_(self, "observables", tuple(o for o in known if o in obs))
        _str("arithmetic", self.arithmetic)
        for field, kind in _FIELD_TYPES.items():
            value = getattr(self, field)
            if isinstance(value, dict):
                set_(self, field, _table(field, value, kind))
            elif not isinstance(value, kind):
                _fail(field, f"must be a {kind.__name__}", getattr(self, field))
        for field in ("initial", "refresh"):
            set_(self, field, distribution(field, getattr(self, field)))
        _str("objective", self.objective, ("min", "max"))
        for field in ("start_row", "end_row"):
            if getattr(self, field) is not None:
                _int(field, getattr(self, field), 0)
        if self.output is not None:
            _str("output", self.output)
        try:
            arith = Arithmetic(self.arithmetic, self.bits)
        except (TypeError, ValueError) as e:
            raise SceneError(str(e)) from None
        t = self.temperature
        if isinstance(t, bool) or not isinstance(t, int | float):
            _fail("temperature", "must be a real number >= 0", t)
        if not (math.isfinite(t) and t >= 0):
            _fail("temperature", "must be finite and >= 0", t)
        set_(self, "temperature", float(t))
        set_(self, "refresh_width", _int("refresh_width", self.refresh_width, 0))
        aging = any(registry.OBSERVABLES[o].waiting_times for o in self.observables)
        shortest = min(s / n for n, s in zip(self.sizes, self.steps_per_size, strict=True))
        models = {}
        for n, run in zip(self.sizes, self.steps_per_size, strict=True):
            waiting = self.aging.steps_for(n, shortest) if aging else ()
            if any(t > run for t in waiting):
                _fail(
                    "aging",
                    f"waiting times must lie within the run (size {n} runs {run} steps)",
                    list(waiting),
                )
            if any(b <= a for a, b in itertools.pairwise(waiting)):
                _fail(
                    "aging.t_over_N",
                    f"must give distinct waiting times at size {n} after "
                    f"rounding to steps (got {list(waiting)}): use fewer or aging.steps",
                    list(self.aging.t_over_n(shortest)),
                )
            try:
                models[n] = Model(
                    lattice_of(
                        self.lattice,
                        self.disorder,
                        n,
                        branches=self.branches,
                        segments=self.segments,
                    ),
                    arith,
                    self.observables,
                    initial=self.initial,
                    refresh=self.refresh,
                    objective=self.objective,
                    start_row=self.start_row,
                    end_row=self.end_row,
                    waiting_times=waiting,
                    temperature=self.temperature,
                    refresh_width=self.refresh_width,
                )
            except ValueError as e:
                raise SceneError(f"{e} (at size {n})") from None
        set_(self, "_models", models)
        for n, s in zip(self.sizes, self.steps_per_size, strict=True):
            for t in self.snapshots.steps_for(n):
                if t > s:
                    _fail("snapshots", f"must lie within the run (size {n} runs {s} steps)", t)
        for n, s in zip(self.sizes, self.samples, strict=True):
            for i in self.snapshots.samples:
                if i >= s and self.snapshots.steps_for(n):
                    _fail("snapshots.samples", f"must be < samples ({s}) for size {n}", i)

    @staticmethod
    def _per_size(field, value, minimum, sizes):
        if isinstance(value, list | tuple):
            if len(value) != len(sizes):
                _fail(field, f"must be one number or one per size ({len(sizes)})", list(value))
            return tuple(_int(f"{field}[{i}]", v, minimum) for i, v in enumerate(value))
        v = _int(field, value, minimum)
        return tuple(v for _ in sizes)

    # --- derived ----------------------------------------------------------------
    @property
    def steps_per_size(self) -> tuple[int, ...]:
        if self.steps is not None:
            return self.steps
        return tuple(steps_of(self.t_over_N, n) for n in self.sizes)

    @property
    def output_path(self) -> Path:
        return Path(self.output if self.output is not None else f"{self.name}.nc")

    @property
    def arithmetic_mode(self) -> Arithmetic:
        return Arithmetic(self.arithmetic, self.bits)

    def model(self, n: int) -> Model:
        """The validated :class:`~jaxshear.dynamics.Model` of size ``n`` (the one currency
        of the model's parameters: the runner and the ensemble take it as it is)."""
        if n not in self._models:
            raise SceneError(f"size must be one of the scene's sizes {list(self.sizes)}, got {n!r}")
        return self._models[n]

    def time_grid(self, n: int) -> np.ndarray:
        steps = self.steps_per_size[self.sizes.index(n)]
        return time_grid(steps, self.grid.linear_until, self.grid.points_per_decade)

    def replace(self, **changes) -> Scene:
        return dataclasses.replace(self, **changes)

    # --- serialisation ----------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain dict (TOML-ready: no None values; lists for sequences)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None or (f.name == "aging" and v == Aging()):
                continue  # (an empty aging table is left out: scenes without one read as before)
            if (f.name, v) in (("temperature", 0.0), ("refresh_width", 0)):
                continue  # (the paper's band and refresh are left out: scenes read as before)
            if isinstance(v, Family):
                v = v.to_dict()
            elif dataclasses.is_dataclass(v):
                v = {
                    k: list(x) if isinstance(x, tuple) else x
                    for k, x in dataclasses.asdict(v).items()
                }
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Scene:
        if not isinstance(data, dict):
            _fail("scene", "must be a table", data)
        _check_keys("scene", data, cls)
        kw = dict(data)
        for field, kind in _FIELD_TYPES.items():
            if field in kw:
                if not isinstance(kw[field], dict):
                    _fail(field, "must be a table", kw[field])
                kw[field] = _table(field, kw[field], kind)
        for field in ("initial", "refresh"):
            if field in kw:
                kw[field] = distribution(field, kw[field])
        return cls(**kw)

    def to_toml(self) -> str:
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    @classmethod
    def from_toml(cls, path: str | Path) -> Scene:
        """Read a scene from a TOML file."""
        path = Path(path)
        if not path.is_file():
            what = "is a folder, not a file" if path.is_dir() else "does not exist"
            raise SceneError(f"scene file {_short(str(path))} {what}")
        try:
            text = path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as e:
            raise SceneError(
                f"scene file {_short(str(path))} is not UTF-8 text (byte {e.object[e.start]:#04x} "
                f"at position {e.start}): TOML files are UTF-8"
            ) from None
        except OSError as e:
            raise SceneError(
                f"scene file {_short(str(path))} cannot be read ({e.strerror})"
            ) from None
        return cls.from_toml_string(text)

    @classmethod
    def from_toml_string(cls, text: str) -> Scene:
        """Read a scene from TOML text."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise SceneError(f"scene is not valid TOML: {e}") from None
        return cls.from_dict(data)


_FIELD_TYPES = {"grid": Grid, "snapshots": Snapshots, "aging": Aging}


def _table(field: str, table: dict, kind):
    """A nested table (dict) as its dataclass, keys checked, errors naming the field."""
    _check_keys(field, table, kind)
    return kind(**table)


def _check_keys(where: str, data: dict, cls) -> None:
    known = [f.name for f in dataclasses.fields(cls)]
    for key in data:
        if key not in known:
            raise SceneError(f"{where}: unknown key {_short(key)} (known: {', '.join(known)})")


def default_scene() -> Scene:
    """The built-in scene of ``jaxshear run``: a quick look at Figs. 2 and 3 (< 1 min)."""
    return Scene(
        name="default",
        sizes=(32, 64, 128),
        samples=(64, 32, 16),
        seed=1,
        t_over_N=100.0,
        snapshots=Snapshots(t_over_N=(1.0, 10.0, 100.0), samples=(0,)),
    )
