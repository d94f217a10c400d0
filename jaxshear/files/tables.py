"""The checks of a scene's fields (one-line errors naming the field, the value and the
rule) and its tables: [grid], [snapshots], [aging] and the distributions."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from jaxshear.core.checks import short_repr
from jaxshear.core.distributions import Family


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
    """Density snapshots: at ``steps`` or at ``t_over_N`` values, of ``samples``; with
    ``last_refresh``, beside each the step of every cell's last refresh (-1: never)."""

    steps: tuple[int, ...] = ()
    t_over_N: tuple[float, ...] = ()  # (the physicist's name, as in the paper)
    samples: tuple[int, ...] = (0,)
    last_refresh: bool = False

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
        if not isinstance(self.last_refresh, bool):
            _fail("snapshots.last_refresh", "must be true or false", self.last_refresh)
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
