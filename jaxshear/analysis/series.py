"""Series of one run: values between grid points, first crossings in time, the bootstrap
over samples, means with their standard errors, local slopes.

A size's series from a file (``ds.sel(size=N)``, dimension ``point``) may end in padding
(t = -1, NaN values; see docs/output-format.md): every helper here skips points with a
negative or non-finite t or no finite value, so such arrays can be passed as they are.
"""

from __future__ import annotations

import numpy as np


def mean_sem(x, axis: int = 0):
    """Mean and standard error along ``axis`` (the sample axis) of the finite entries.

    For a 1-D input, two floats; otherwise two arrays, NaN where a column has no finite
    entry (mean) or fewer than two (error). The error is the sample standard deviation
    (ddof = 1) over the square root of the count."""
    x = np.moveaxis(np.asarray(x, dtype=float), axis, 0)
    ok = np.isfinite(x)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.where(ok, x, 0.0).sum(axis=0) / n
        v = np.where(ok, (x - m) ** 2, 0.0).sum(axis=0) / (n - 1)
        mean = np.where(n > 0, m, np.nan)
        sem = np.where(n > 1, np.sqrt(v / n), np.nan)
    if mean.ndim == 0:
        return float(mean), float(sem)
    return mean, sem


def crossing_time(t, y, level: float, log: bool = True) -> float:
    """First t at which y falls to ``level`` or below, interpolated between the grid points
    that bracket it (linearly in log t and log y when ``log``); nan if it never does.

    y[0] must lie above ``level``; non-finite entries and t < 0 (padding) are skipped."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(t) & np.isfinite(y) & (t >= 0)
    if log:
        keep &= (t > 0) & (y > 0)
    t, y = t[keep], y[keep]
    below = np.flatnonzero(y <= level)
    if below.size == 0 or below[0] == 0:
        return float("nan")
    k = below[0]
    if log:
        t0, t1, y0, y1, lv = (
            np.log(t[k - 1]),
            np.log(t[k]),
            np.log(y[k - 1]),
            np.log(y[k]),
            np.log(level),
        )
        return float(np.exp(t0 + (t1 - t0) * (lv - y0) / (y1 - y0)))
    return float(t[k - 1] + (t[k] - t[k - 1]) * (level - y[k - 1]) / (y[k] - y[k - 1]))


def bootstrap(
    per_sample: np.ndarray, statistic, n_boot: int = 1000, seed: int = 0, axis: int = 0
) -> tuple[float, float, np.ndarray]:
    """Bootstrap over samples: ``statistic`` of the per-sample array resampled with
    replacement along ``axis`` (the sample axis). Returns (value on the data, standard
    error of the replicates, replicates)."""
    per_sample = np.asarray(per_sample)
    rng = np.random.default_rng(seed)
    n = per_sample.shape[axis]
    reps = np.array(
        [statistic(np.take(per_sample, rng.integers(0, n, n), axis=axis)) for _ in range(n_boot)],
        dtype=float,
    )
    finite = reps[np.isfinite(reps)]
    err = float(np.std(finite, ddof=1)) if finite.size > 1 else float("nan")
    return float(statistic(per_sample)), err, reps


def crossing_time_bootstrap(
    t, per_sample: np.ndarray, level: float, n_boot: int = 1000, seed: int = 0, log: bool = True
) -> tuple[float, float]:
    """Crossing time of the ensemble mean of ``per_sample`` (samples x times) through
    ``level`` (see :func:`crossing_time`), with its bootstrap standard error over samples.
    Replicates that never cross are dropped from the error. Points with a negative or
    non-finite t (padding) or no finite sample are left out; the mean at each point is
    over the samples recorded there (NaN entries skipped)."""
    t = np.asarray(t, dtype=float)
    per_sample = np.asarray(per_sample, dtype=float)
    keep = np.isfinite(t) & (t >= 0) & np.any(np.isfinite(per_sample), axis=0)
    t, per_sample = t[keep], per_sample[:, keep]

    def stat(x):
        return crossing_time(t, _mean_recorded(x), level, log=log)

    value, err, _ = bootstrap(per_sample, stat, n_boot=n_boot, seed=seed)
    return value, err


def value_at(t, per_sample: np.ndarray, at: float, log: bool = True) -> tuple[float, float]:
    """Ensemble mean and standard error at the time ``at``, which need not be a grid point:
    each sample's series is interpolated between the two recorded grid points that bracket
    ``at`` (linearly in log t when ``log``, else in t), then averaged over the samples
    (NaN entries skipped; the error is the standard error of the interpolated values).
    ``at`` on a grid point gives that point's values exactly; outside the recorded range,
    or with no finite value at the bracketing points, (nan, nan).

    per_sample: (samples, times) or (times,). Points with a negative or non-finite t
    (padding) are skipped."""
    t = np.asarray(t, dtype=float)
    y = np.atleast_2d(np.asarray(per_sample, dtype=float))
    keep = np.isfinite(t) & (t >= 0)
    if log:
        keep &= t > 0
    t, y = t[keep], y[:, keep]
    order = np.argsort(t)
    t, y = t[order], y[:, order]
    if t.size == 0 or not (t[0] <= at <= t[-1]):
        return float("nan"), float("nan")
    k = int(np.searchsorted(t, at))
    if t[k] == at:
        v = y[:, k]
    else:
        x0, x1, x = (np.log(t[k - 1]), np.log(t[k]), np.log(at)) if log else (t[k - 1], t[k], at)
        w = (x - x0) / (x1 - x0)
        v = (1 - w) * y[:, k - 1] + w * y[:, k]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    err = float(np.std(v, ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")
    return float(np.mean(v)), err


def samples_at(t, per_sample, times) -> np.ndarray:
    """Each sample's value at each of ``times`` (samples x times), interpolated linearly in
    log t between the two grid points that bracket it, as :func:`value_at` does before it
    averages (NaN outside the recorded range): the per-sample values whose covariance a
    fit across times needs. Points with t <= 0 or a non-finite t are skipped."""
    t = np.asarray(t, dtype=float)
    ps = np.atleast_2d(np.asarray(per_sample, dtype=float))
    keep = np.isfinite(t) & (t > 0)
    t, ps = t[keep], ps[:, keep]
    out = np.full((ps.shape[0], len(times)), np.nan)
    for j, at in enumerate(times):
        if t.size == 0 or not (t[0] <= at <= t[-1]):
            continue
        k = int(np.searchsorted(t, at))
        if t[k] == at:
            out[:, j] = ps[:, k]
            continue
        w = (np.log(at) - np.log(t[k - 1])) / (np.log(t[k]) - np.log(t[k - 1]))
        out[:, j] = (1 - w) * ps[:, k - 1] + w * ps[:, k]
    return out


def _mean_recorded(x: np.ndarray) -> np.ndarray:
    """Mean over axis 0 of the finite entries (NaN where there is none), as np.nanmean
    computes it but without its warning for a column with no finite entry."""
    missing = np.isnan(x)
    total = np.sum(np.where(missing, 0.0, x), axis=0)
    count = np.sum(~missing, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan)


def local_slope(t, y) -> tuple[np.ndarray, np.ndarray]:
    """d ln y / d ln t by central differences on the points with t > 0 and y > 0:
    returns (geometric midpoints of t, slopes)."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(t) & np.isfinite(y) & (t > 0) & (y > 0)
    lt, ly = np.log(t[keep]), np.log(y[keep])
    return np.exp(0.5 * (lt[1:] + lt[:-1])), np.diff(ly) / np.diff(lt)


def rise_time(t, y, level: float, log: bool = True) -> float:
    """First t at which y rises to ``level`` or above, interpolated linearly in y (and in
    log t when ``log``) between the grid points that bracket it; nan if it never does or
    if y already lies at or above ``level`` at the first point. Non-finite entries and
    t < 0 (padding), and t = 0 when ``log``, are skipped. Linear in y, so ``level`` may
    be the largest value y can take (e.g. a fraction reaching 1: the first grid point
    where it does)."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(t) & np.isfinite(y) & (t >= 0)
    if log:
        keep &= t > 0
    t, y = t[keep], y[keep]
    above = np.flatnonzero(y >= level)
    if above.size == 0 or above[0] == 0:
        return float("nan")
    k = above[0]
    w = (level - y[k - 1]) / (y[k] - y[k - 1])
    if log:
        return float(np.exp(np.log(t[k - 1]) + w * (np.log(t[k]) - np.log(t[k - 1]))))
    return float(t[k - 1] + w * (t[k] - t[k - 1]))
