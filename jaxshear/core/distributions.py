"""Distributions of the densities: the named families (:class:`Family`) with their
parameters, fixed-point grids and exact word-to-level maps from the canonical 32-bit words
(:mod:`jaxshear.core.rng`). The families, their grids, exactness and caps: docs/distributions.md.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import jax.numpy as jnp
import numpy as np

from jaxshear.core.checks import short_repr

FAMILIES = ("uniform", "exponential", "geometric", "bernoulli", "discrete", "quantiles")
PARAMS = {
    "uniform": (),
    "exponential": ("rate", "cap"),
    "geometric": ("q", "cap"),
    "bernoulli": ("p",),
    "discrete": ("values", "probabilities"),
    "quantiles": ("values",),
}
DEFAULTS = {"exponential": {"rate": 1.0, "cap": 25.0}, "geometric": {"cap": 1000}}


def _fail(field, rule, value):
    raise ValueError(f"{field} {rule}, got {short_repr(value)}")


@dataclasses.dataclass(frozen=True)
class Family:
    """A validated distribution (hashable: parameters are tuples of numbers)."""

    name: str = "uniform"
    params: tuple = ()  # ((key, value), ...) sorted by key; list values as tuples

    @classmethod
    def make(cls, name: str = "uniform", where: str = "distribution", **params) -> Family:
        if name not in FAMILIES:
            _fail(f"{where}.family", f"must be one of {FAMILIES}", name)
        for key in params:
            if key not in PARAMS[name]:
                _fail(
                    f"{where}",
                    f"has no parameter {key!r} for family {name!r} (known: "
                    f"{', '.join(PARAMS[name]) or 'none'})",
                    key,
                )
        full = {**DEFAULTS.get(name, {}), **params}
        missing = [k for k in PARAMS[name] if k not in full]
        if missing:
            _fail(f"{where}", f"needs the parameter(s) {missing} for family {name!r}", params)
        for key, v in full.items():
            if isinstance(v, list | tuple):
                full[key] = tuple(_number(f"{where}.{key}[{i}]", x) for i, x in enumerate(v))
            else:
                full[key] = _number(f"{where}.{key}", v)
        fam = cls(name, tuple(sorted(full.items())))
        fam._validate(where)
        return fam

    @property
    def p(self) -> dict:
        return dict(self.params)

    def _validate(self, where):
        p = self.p
        if self.name == "exponential":
            if p["rate"] <= 0:
                _fail(f"{where}.rate", "must be > 0", p["rate"])
            if p["cap"] <= 0:
                _fail(f"{where}.cap", "must be > 0", p["cap"])
        elif self.name == "geometric":
            if not 0 < p["q"] < 1:
                _fail(f"{where}.q", "must lie in (0, 1)", p["q"])
            if p["cap"] < 1 or p["cap"] != int(p["cap"]):
                _fail(f"{where}.cap", "must be a positive integer", p["cap"])
        elif self.name == "bernoulli":
            if not 0 <= p["p"] <= 1:
                _fail(f"{where}.p", "must lie in [0, 1]", p["p"])
        elif self.name == "discrete":
            v, pr = p["values"], p["probabilities"]
            if len(v) != len(pr) or not v:
                _fail(f"{where}.probabilities", "must be as many as the values (>= 1)", pr)
            if any(x < 0 for x in pr) or abs(sum(pr) - 1) > 1e-9:
                _fail(f"{where}.probabilities", "must be >= 0 and sum to 1", pr)
            if any(b <= a for a, b in itertools.pairwise(v)):
                _fail(f"{where}.values", "must increase strictly", v)
        elif self.name == "quantiles":
            v = p["values"]
            if len(v) < 2 or (len(v) & (len(v) - 1)):
                _fail(f"{where}.values", "must hold a power of two (>= 2) of quantiles", len(v))
            if any(b < a for a, b in itertools.pairwise(v)):
                _fail(f"{where}.values", "must not decrease (a quantile function)", v)

    # --- the fixed-point grid -------------------------------------------------------------
    @property
    def integer_valued(self) -> bool:
        return self.name in ("geometric", "bernoulli")

    def grid(self, bits: int) -> tuple[int, float]:
        """(k, c): value = (m + c) / 2**k."""
        if self.integer_valued:
            return 0, 0.0
        if self.name in ("discrete", "quantiles"):
            return bits, 0.0
        return bits, 0.5

    def max_level(self, bits: int) -> int:
        p = self.p
        if self.name == "uniform":
            return 2**bits - 1
        if self.name == "exponential":
            return math.floor(p["cap"] * 2**bits)
        if self.name == "geometric":
            return int(p["cap"])
        if self.name == "bernoulli":
            return 1
        return round(max(p["values"]) * 2**bits)

    def min_level(self, bits: int) -> int:
        if self.name in ("discrete", "quantiles"):
            return round(min(self.p["values"]) * 2**bits)
        return 0

    @property
    def truncation(self) -> float:
        """Probability that a draw is capped (0 for bounded laws)."""
        p = self.p
        if self.name == "exponential":
            return math.exp(-p["rate"] * p["cap"])
        if self.name == "geometric":
            return p["q"] ** (int(p["cap"]) + 1)
        return 0.0

    def mean(self, bits: int) -> float:
        """Mean value of a draw (of the grid's values for the table families, of the
        continuous law for exponential; geometric: the uncapped law's)."""
        p = self.p
        if self.name == "uniform":
            return 0.5
        if self.name == "exponential":
            return 1 / p["rate"]
        if self.name == "geometric":
            return p["q"] / (1 - p["q"])
        if self.name == "bernoulli":
            return p["p"]
        if self.name == "quantiles":
            v = np.rint(np.asarray(p["values"]) * 2**bits)
            return float(v.mean() / 2**bits)
        levels, cum = self._table(bits)
        probs = np.diff(np.concatenate([[0.0], cum]))
        return float(np.dot(probs, levels) / 2**bits)

    def bounds(self) -> tuple[float, float]:
        """(inf, sup) of the law's support (the cap for unbounded laws): the values <rho>
        tends to when the band maximises / minimises."""
        p = self.p
        if self.name == "uniform":
            return 0.0, 1.0
        if self.name in ("exponential", "geometric"):
            return 0.0, float(p["cap"])
        if self.name == "bernoulli":
            return 0.0, 1.0
        return float(min(p["values"])), float(max(p["values"]))

    def support(self, bits: int) -> tuple[float, float]:
        """(lowest, highest) value a draw can take on the grid."""
        k, c = self.grid(bits)
        return (self.min_level(bits) + c) / 2**k, (self.max_level(bits) + c) / 2**k

    # --- drawing -------------------------------------------------------------------------
    def _table(self, bits):
        """(levels, cumulative probabilities) of the table families."""
        p = self.p
        if self.name == "bernoulli":
            return np.array([0, 1]), np.array([1 - p["p"], 1.0])
        if self.name == "discrete":
            levels = np.rint(np.asarray(p["values"]) * 2**bits).astype(np.int64)
            return levels, np.cumsum(p["probabilities"])
        raise AssertionError(self.name)

    def thresholds(self, bits: int) -> tuple[np.ndarray, np.ndarray]:
        """Table families: (uint32 thresholds, int levels): level = levels[i] where i is the
        number of thresholds <= u."""
        levels, cum = self._table(bits)
        thr = np.floor(np.clip(cum[:-1], 0, 1) * 2.0**32).astype(np.uint64)
        return np.minimum(thr, 2**32 - 1).astype(np.uint32), levels

    def levels(self, words, bits: int):
        """Levels (int64) of canonical uint32 words (JAX arrays, inside kernels)."""
        if self.name == "uniform":
            return (words >> jnp.uint32(32 - bits)).astype(jnp.int64)
        if self.name == "quantiles":
            v = np.rint(np.asarray(self.p["values"]) * 2**bits).astype(np.int64)
            shift = 32 - int(math.log2(v.size))
            return jnp.asarray(v)[(words >> jnp.uint32(shift)).astype(jnp.int32)]
        if self.name in ("bernoulli", "discrete"):
            thr, lv = self.thresholds(bits)
            idx = jnp.searchsorted(jnp.asarray(thr), words, side="right")
            return jnp.asarray(lv)[idx]
        u = (words.astype(jnp.float64) + 0.5) * 2.0**-32
        p = self.p
        if self.name == "exponential":
            e = -jnp.log(u) / p["rate"]
            m = jnp.floor(e * 2.0**bits)
        else:  # geometric: floor(ln U / ln q)
            m = jnp.floor(jnp.log(u) / math.log(p["q"]))
        return jnp.minimum(m, self.max_level(bits)).astype(jnp.int64)

    def to_dict(self) -> dict:
        return {
            "family": self.name,
            **{k: list(v) if isinstance(v, tuple) else v for k, v in self.params},
        }


def _number(field, v):
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        _fail(field, "must be a number", v)
    if not math.isfinite(v):
        _fail(field, "must be finite", v)
    return float(v)


UNIFORM = Family("uniform", ())
