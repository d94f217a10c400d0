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
import tomllib
from pathlib import Path

import numpy as np

from jaxshear.core import rng
from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.distributions import UNIFORM, Family
from jaxshear.core.lattice import LATTICES, MIN_WIDTH, generations, lattice_of
from jaxshear.dynamics import Model
from jaxshear.dynamics import observables as registry
from jaxshear.dynamics.observables import DEFAULT
from jaxshear.dynamics.recording import time_grid
from jaxshear.files.tables import (
    Aging,
    Grid,
    SceneError,
    Snapshots,
    _fail,
    _int,
    _number,
    _seq,
    _short,
    _str,
    distribution,
    steps_of,
)

# The top-level keys that are the Model's own parameters, passed to it as they are (the
# Model checks them); the lattice, arithmetic, observables and waiting times are built
# from several keys and tables.
MODEL_KEYS = tuple(
    f.name
    for f in dataclasses.fields(Model)
    if f.name not in ("lattice", "arithmetic", "observables", "waiting_times")
)
MAX_NAME = 200  # bytes of a scene name: "<name>.nc" and its checkpoint names must fit a file name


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
        if self.output is not None:
            _str("output", self.output)
        try:
            arith = Arithmetic(self.arithmetic, self.bits)
        except (TypeError, ValueError) as e:
            raise SceneError(str(e)) from None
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
                    waiting_times=waiting,
                    **{f: getattr(self, f) for f in MODEL_KEYS},
                )
            except ValueError as e:
                raise SceneError(f"{e} (at size {n})") from None
        set_(self, "_models", models)
        # the model's rules, checked once there (the messages name the key), give the
        # scene its validated values
        first = models[self.sizes[0]]
        for f in MODEL_KEYS:
            set_(self, f, getattr(first, f))
        for n, s in zip(self.sizes, self.steps_per_size, strict=True):
            for t in self.snapshots.steps_for(n):
                if t > s:
                    _fail("snapshots", f"must lie within the run (size {n} runs {s} steps)", t)
        for n, s in zip(self.sizes, self.samples, strict=True):
            for i in self.snapshots.samples:
                if i >= s and self.snapshots.steps_for(n):
                    _fail("snapshots.samples", f"must be < samples ({s}) for size {n}", i)
        if self.snapshots.last_refresh and not any(
            c.name == "refresh_times" for c in first.carries
        ):
            _fail(
                "snapshots.last_refresh",
                "needs the cells' refresh times: add age_distribution or persistence to the "
                "observables",
                True,
            )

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
            if f.name == "snapshots" and not v["last_refresh"]:
                del v["last_refresh"]  # (the density snapshots only: scenes read as before)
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
