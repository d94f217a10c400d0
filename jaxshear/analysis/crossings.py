"""Crossings and thresholds with their systematics: where a curve of ensemble means
crosses a level, computed with three interpolations in the same variables (linear,
PCHIP, cubic spline), the systematic error being half their range, quoted beside the
bootstrap error over samples; and a threshold scan (the crossing against the level).

The points of the curve may share their samples (one run's curve in time: a 2-D array,
samples x points, resampled by rows) or have samples of their own (one scene per point,
e.g. one per temperature: a list of 1-D arrays, each resampled on its own)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import interpolate, optimize

from jaxshear.analysis.fits import Fit, constancy_test, fit_power_law
from jaxshear.analysis.report import fmt

METHODS = ("linear", "pchip", "spline")


def _variables(x, y, log_x: bool, log_y: bool):
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    if log_x:
        keep &= x > 0
    if log_y:
        keep &= y > 0
    x, y = x[keep], y[keep]
    order = np.argsort(x)
    x, y = x[order], y[order]
    with np.errstate(divide="ignore"):
        return (np.log(x) if log_x else x), (np.log(y) if log_y else y)


def interpolated_crossing(
    x, y, level: float, method: str = "linear", log_x: bool = True, log_y: bool = False
) -> float:
    """The first x at which the curve y(x) reaches ``level`` (from either side: the side
    of the first point), interpolated in (log x if ``log_x``, log y if ``log_y``) by
    ``method``: "linear" (the chord between the two bracketing points), "pchip"
    (monotone cubic Hermite through all points) or "spline" (not-a-knot cubic spline
    through all points); for the cubics, the root inside the bracket of the data's first
    crossing. nan if the curve never reaches the level or starts on it."""
    if method not in METHODS:
        raise ValueError(f"method: {method!r} is not one of {', '.join(METHODS)}")
    u, v = _variables(x, y, log_x, log_y)
    if log_y and level <= 0:
        return float("nan")
    lv = np.log(level) if log_y else float(level)
    if u.size < 2:
        return float("nan")
    side = np.sign(v[0] - lv)
    if side == 0:
        return float("nan")
    reached = np.flatnonzero(np.sign(v - lv) != side)
    if reached.size == 0:
        return float("nan")
    k = int(reached[0])
    if v[k] == lv:
        root = u[k]
    elif method == "linear" or u.size < 3:
        root = u[k - 1] + (u[k] - u[k - 1]) * (lv - v[k - 1]) / (v[k] - v[k - 1])
    else:
        f = (
            interpolate.PchipInterpolator(u, v)
            if method == "pchip"
            else interpolate.CubicSpline(u, v, bc_type="not-a-knot")
        )
        root = optimize.brentq(lambda s: float(f(s)) - lv, u[k - 1], u[k])
    return float(np.exp(root) if log_x else root)


@dataclass(frozen=True)
class Crossing:
    """A crossing: ``value`` by the linear interpolation, ``stat`` its bootstrap error
    over samples, ``syst`` half the range of the three interpolations on the data,
    ``methods`` each interpolation's value, ``failed`` the bootstrap replicates that did
    not cross (left out of ``stat``), ``level`` the level crossed."""

    value: float
    stat: float
    syst: float
    methods: dict
    failed: int
    level: float

    def text(self, digits: int = 3) -> str:
        """'0.37 +- 0.003 (stat) +- 0.02 (syst)'."""
        if not np.isfinite(self.value):
            return "n/a (no crossing)"
        if not np.isfinite(self.stat):
            return fmt(self.value, digits=digits)
        return f"{fmt(self.value, self.stat, digits)} (stat) +- {self.syst:.2g} (syst)"

    @property
    def total(self) -> float:
        """stat and syst added in quadrature."""
        return float(np.hypot(self.stat, self.syst))


def _means(samples, paired: bool):
    from jaxshear.analysis.series import _mean_recorded

    if paired:
        return _mean_recorded(samples)
    return np.array(
        [np.mean(s[np.isfinite(s)]) if np.any(np.isfinite(s)) else np.nan for s in samples]
    )


def crossing_with_systematics(
    x,
    samples,
    level,
    log_x: bool = True,
    log_y: bool = False,
    n_boot: int = 1000,
    seed: int = 0,
) -> Crossing:
    """Crossing of the ensemble means through ``level`` with its statistical and
    systematic errors (:class:`Crossing`).

    samples: a 2-D array (samples x points, the points share samples: resampled by rows)
        or a list of 1-D arrays, one per point (independent samples: each resampled on
        its own); NaN entries are skipped in the means.
    level: a number, or a function of the means (recomputed on every replicate), e.g. a
        level halfway between two of them."""
    paired = not isinstance(samples, list | tuple)
    if paired:
        samples = np.asarray(samples, dtype=float)
    else:
        samples = [np.asarray(s, dtype=float) for s in samples]

    def level_of(means):
        return float(level(means)) if callable(level) else float(level)

    means = _means(samples, paired)
    lv = level_of(means)
    by_method = {
        m: interpolated_crossing(x, means, lv, method=m, log_x=log_x, log_y=log_y) for m in METHODS
    }
    vals = np.array(list(by_method.values()))
    syst = float(0.5 * (np.max(vals) - np.min(vals))) if np.all(np.isfinite(vals)) else np.nan
    rng = np.random.default_rng(seed)
    reps = []
    for _ in range(n_boot):
        if paired:
            n = samples.shape[0]
            res = samples[rng.integers(0, n, n)]
        else:
            res = [s[rng.integers(0, s.size, s.size)] for s in samples]
        mb = _means(res, paired)
        reps.append(interpolated_crossing(x, mb, level_of(mb), log_x=log_x, log_y=log_y))
    reps = np.asarray(reps)
    finite = reps[np.isfinite(reps)]
    stat = float(np.std(finite, ddof=1)) if finite.size > 1 else float("nan")
    return Crossing(by_method["linear"], stat, syst, by_method, int(reps.size - finite.size), lv)


def threshold_scan(x, samples, levels, **kwargs) -> list[Crossing]:
    """The crossing (:func:`crossing_with_systematics`, same keywords) at each of
    ``levels``: how a threshold-defined quantity depends on its threshold."""
    return [crossing_with_systematics(x, samples, lv, **kwargs) for lv in levels]


@dataclass(frozen=True)
class SizeDependence:
    """Does a crossing depend on the size? ``constancy``: the chi^2 test that the sizes'
    values are one constant with their stat and syst errors added in quadrature (rejected:
    the sizes differ beyond stat + syst); ``power``: value ~ N^z fitted with the stat
    errors (independent sizes); ``z_methods``: z from each interpolation's values, whose
    half range ``z_syst`` is the interpolation systematic of z; ``spread``: the value at
    the largest N minus that at the smallest (``spread_err``: stat and syst of both in
    quadrature; ``spread_methods``: by each interpolation)."""

    constancy: Fit
    power: Fit
    z_methods: dict
    spread: float
    spread_err: float
    spread_methods: dict

    @property
    def z_syst(self) -> float:
        v = list(self.z_methods.values())
        return 0.5 * (max(v) - min(v))

    @property
    def differ(self) -> bool:
        return self.constancy.rejected

    def z_text(self) -> str:
        """'z = -0.011 +- 0.0029 +- 0.0035 (stat, syst; chi2/dof = 0.85, p = 0.36)', or
        the power law's rejection."""
        if self.power.rejected:
            return f"a power law N^z is rejected ({self.power.brief(2)})"
        return (
            f"z = {fmt(self.power.value('z'), self.power.error('z'), 2, self.z_syst)} "
            f"(stat, syst; {self.power.brief(2)})"
        )


def size_dependence(sizes, crossings) -> SizeDependence:
    """:class:`SizeDependence` of one crossing (:class:`Crossing`) at each of ``sizes``
    (independent runs, ascending)."""
    values = np.array([c.value for c in crossings])
    stat = np.array([c.stat for c in crossings])
    total = np.array([c.total for c in crossings])
    z_methods = {
        m: fit_power_law(sizes, [c.methods[m] for c in crossings], stat).value("z") for m in METHODS
    }
    return SizeDependence(
        constancy_test(values, total),
        fit_power_law(sizes, values, stat),
        z_methods,
        float(values[-1] - values[0]),
        float(np.hypot(total[0], total[-1])),
        {m: crossings[-1].methods[m] - crossings[0].methods[m] for m in METHODS},
    )
