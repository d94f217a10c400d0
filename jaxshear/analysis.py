"""Analysis of ensemble results: data-collapse quality, crossing times, bootstrap.

NumPy only (no xarray), so it works on arrays from :func:`jaxshear.simulate` or from a
result file alike. A size's series from a file (``ds.sel(size=N)``, dimension ``point``)
may end in padding (t = -1, NaN values; see docs/output-format.md): every helper here skips
points with a negative or non-finite t or no finite value, so such arrays can be passed
as they are.
"""

from __future__ import annotations

import numpy as np


def collapse_quality(curves) -> tuple[float, int]:
    """Quality S of a data collapse (J. Houdayer and A. K. Hartmann, Phys. Rev. B 70,
    014418, 2004): how far each curve's points lie from the master curve estimated from
    the *other* curves, in units of their combined errors.

    curves: sequence of (x, y, dy) arrays, one per system size, in already-scaled
        variables (e.g. x = log t/N, y = log d/N); points with non-finite values or
        dy <= 0 are dropped.
    Returns (S, n): S = (1/n) sum over points of (y - Y)^2 / (dy^2 + dY^2), over the n
    points that fall inside the x-range of at least one other curve; Y and dY are the
    inverse-variance weighted mean (and its error) of the other curves' values at x,
    each linearly interpolated between its two neighbouring points. For curves that
    collapse within their errors S is about 1; S >> 1 means they do not. n = 0 gives
    S = nan.
    """
    clean = []
    for x, y, dy in curves:
        x, y, dy = (np.asarray(a, dtype=float) for a in (x, y, dy))
        keep = np.isfinite(x) & np.isfinite(y) & np.isfinite(dy) & (dy > 0)
        order = np.argsort(x[keep])
        clean.append((x[keep][order], y[keep][order], dy[keep][order]))
    if not clean:
        return float("nan"), 0
    # every curve's points at once against each other curve j in turn (the sums over j
    # run in the same order as a loop over the pairs would, so S is the same to the bit)
    sizes = [c[0].size for c in clean]
    owner = np.repeat(np.arange(len(clean)), sizes)
    xa = np.concatenate([c[0] for c in clean])
    num = np.zeros(xa.size)
    den = np.zeros(xa.size)
    for j, (xj, yj, dyj) in enumerate(clean):
        if xj.size < 2:
            continue
        inside = (xa >= xj[0]) & (xa <= xj[-1]) & (owner != j)
        k = np.clip(np.searchsorted(xj, xa, side="right") - 1, 0, xj.size - 2)
        w = (xa - xj[k]) / (xj[k + 1] - xj[k])
        yint = (1 - w) * yj[k] + w * yj[k + 1]
        var = ((1 - w) * dyj[k]) ** 2 + (w * dyj[k + 1]) ** 2
        num += np.where(inside, yint / var, 0.0)
        den += np.where(inside, 1.0 / var, 0.0)
    total, n, start = 0.0, 0, 0
    for (_xi, yi, dyi), size in zip(clean, sizes, strict=True):
        nu, de = num[start : start + size], den[start : start + size]
        start += size
        covered = de > 0
        big_y = nu[covered] / de[covered]
        big_dy2 = 1.0 / de[covered]
        total += float(np.sum((yi[covered] - big_y) ** 2 / (dyi[covered] ** 2 + big_dy2)))
        n += int(covered.sum())
    return (total / n if n else float("nan")), n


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


def _mean_recorded(x: np.ndarray) -> np.ndarray:
    """Mean over axis 0 of the finite entries (NaN where there is none), as np.nanmean
    computes it but without its warning for a column with no finite entry."""
    missing = np.isnan(x)
    total = np.sum(np.where(missing, 0.0, x), axis=0)
    count = np.sum(~missing, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan)


def band_profile(field: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean density against the signed row distance from the band (PRL 84, 3851: the band
    "trapped in the middle" of a dense "canyon").

    field: site field (L, W), NaN off the lattice (tilted); rows: the band's row in each
    column (L,). Returns (offsets -W/2 .. W/2 - 1, mean over columns of the density at
    row rows[x] + offset, NaN cells left out)."""
    field = np.asarray(field, dtype=float)
    length, width = field.shape
    offsets = np.arange(-(width // 2), width - width // 2)
    idx = (np.asarray(rows)[:, None] + offsets[None, :]) % width
    vals = field[np.arange(length)[:, None], idx]
    count = np.sum(np.isfinite(vals), axis=0)
    total = np.sum(np.where(np.isfinite(vals), vals, 0.0), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return offsets, np.where(count > 0, total / count, np.nan)


def local_slope(t, y) -> tuple[np.ndarray, np.ndarray]:
    """d ln y / d ln t by central differences on the points with t > 0 and y > 0:
    returns (geometric midpoints of t, slopes)."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(t) & np.isfinite(y) & (t > 0) & (y > 0)
    lt, ly = np.log(t[keep]), np.log(y[keep])
    return np.exp(0.5 * (lt[1:] + lt[:-1])), np.diff(ly) / np.diff(lt)


def fit_power_laws(t, y, dy, exponents=None, n_terms: int = 2):
    """Weighted least-squares fit of y(t) = sum_i a_i t**(-e_i), i = 1..n_terms (1 or 2),
    with amplitudes a_i >= 0: every exponent combination on the grid ``exponents``
    (default 0.002 .. 2, log-spaced, 200 values) gets its best amplitudes by linear least
    squares, and the combination of least chi^2 wins. Returns (exponents, amplitudes,
    chi2 per degree of freedom), exponents ascending."""
    t, y, dy = (np.asarray(a, dtype=float) for a in (t, y, dy))
    keep = np.isfinite(t) & np.isfinite(y) & np.isfinite(dy) & (dy > 0) & (t > 0)
    t, y, dy = t[keep], y[keep], dy[keep]
    grid = np.geomspace(0.002, 2.0, 200) if exponents is None else np.asarray(exponents)
    best = (np.inf, None, None)
    logt = np.log(t)
    cols = np.exp(-grid[:, None] * logt[None, :]) / dy[None, :]  # (grid, points)
    target = y / dy
    if n_terms == 1:
        for i, e in enumerate(grid):
            c = cols[i]
            a = max(float(c @ target / (c @ c)), 0.0)
            chi2 = float(np.sum((target - a * c) ** 2))
            if chi2 < best[0]:
                best = (chi2, (e,), (a,))
    else:
        # every pair (i < j) at once: column j orthogonalised against column i (one
        # Gram-Schmidt step), the amplitudes from the two projections, chi^2 from the
        # residual; pairs with a negative amplitude are out. argmin takes the first of
        # equal minima in (i, j) order, as a loop over the pairs would.
        i, j = np.triu_indices(grid.size, 1)
        ci, cj = cols[i], cols[j]
        nii = np.einsum("kp,kp->k", ci, ci)
        pij = np.einsum("kp,kp->k", ci, cj) / nii
        r = cj - pij[:, None] * ci
        aj = (r @ target) / np.einsum("kp,kp->k", r, r)
        ai = (ci @ target) / nii - pij * aj
        res = target[None, :] - ai[:, None] * ci - aj[:, None] * cj
        chi2 = np.where((ai < 0) | (aj < 0), np.inf, np.einsum("kp,kp->k", res, res))
        k = int(np.argmin(chi2)) if chi2.size else 0
        if chi2.size and np.isfinite(chi2[k]):
            best = (float(chi2[k]), (grid[i[k]], grid[j[k]]), (float(ai[k]), float(aj[k])))
    dof = max(t.size - 2 * n_terms, 1)
    return np.array(best[1]), np.array(best[2]), best[0] / dof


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


def homogeneous_age_distribution(t: int, f: float, n_bins: int = 33) -> np.ndarray:
    """Expected age distribution at time t of the homogeneous null model, in the bins of
    the ``age_distribution`` observable ([2^b, 2^(b+1)), b = 0..n_bins-1): every step
    refreshes the same number of cells, chosen uniformly at random, so that each cell is
    refreshed at each step with probability f, independently across steps. The age is
    the steps since the last refresh (1 .. t) or t + 1 for a cell never refreshed, so
    P(age >= a) = (1 - f)^(a - 1) for 1 <= a <= t + 1 and 0 beyond: ages are geometric,
    truncated at t + 1. Exact; sums to 1."""
    edges = 2.0 ** np.arange(n_bins + 1)

    def survival(a):
        return np.where(a <= t + 1, (1.0 - f) ** (a - 1), 0.0)

    return survival(edges[:-1]) - survival(edges[1:])


def homogeneous_refresh_fraction(t, f: float, k: int) -> np.ndarray:
    """Expected fraction of the cells refreshed at least k times in t steps in the
    homogeneous null model (see :func:`homogeneous_age_distribution`): P(Binomial(t, f)
    >= k), exact, for an array of t >= 0 and a small k >= 1."""
    t = np.asarray(t, dtype=float)
    below = np.zeros_like(t)
    binom = np.ones_like(t)  # C(t, j), built up j by j
    for j in range(k):
        if j > 0:
            binom = binom * (t - (j - 1)) / j
        below = below + np.where(t >= j, binom * f**j * (1.0 - f) ** np.maximum(t - j, 0), 0.0)
    return np.clip(1.0 - below, 0.0, 1.0)


def fit_log_linear(g, y, dy) -> tuple[float, float, float, int]:
    """Weighted least-squares fit of ln y = a + b g (g: any transform of the abscissa, e.g.
    rho, rho^2, 1/(1 - rho), ln(1 - rho)), with the error of ln y taken as dy / y.
    Points with non-finite values, y <= 0 or dy <= 0 are dropped. Returns (a, b,
    chi^2 per degree of freedom, degrees of freedom = points - 2); with fewer than 3
    points the chi^2 per degree of freedom is nan."""
    g, y, dy = (np.asarray(v, dtype=float) for v in (g, y, dy))
    keep = np.isfinite(g) & np.isfinite(y) & np.isfinite(dy) & (y > 0) & (dy > 0)
    g, ly, s = g[keep], np.log(y[keep]), dy[keep] / y[keep]
    if g.size < 2:
        return float("nan"), float("nan"), float("nan"), 0
    m = np.stack([np.ones_like(g), g], axis=1) / s[:, None]
    (a, b), *_ = np.linalg.lstsq(m, ly / s, rcond=None)
    chi2 = float(np.sum((ly - a - b * g) ** 2 / s**2))
    dof = g.size - 2
    return float(a), float(b), (chi2 / dof if dof > 0 else float("nan")), dof


def best_collapse_exponent(curves_of, grid, refine: int = 10) -> tuple[float, float]:
    """The exponent mu that minimises the collapse quality S (:func:`collapse_quality`)
    of ``curves_of(mu)`` (a function returning the curves for a trial exponent): S on
    the grid ``grid`` (ascending), then on ``refine`` + 1 evenly spaced points between the
    grid neighbours of the best grid value. Returns (mu, S at mu); (nan, nan) if S is
    nowhere finite."""
    grid = np.asarray(grid, dtype=float)

    def s_of(mu):
        return collapse_quality(curves_of(mu))[0]

    s = np.array([s_of(m) for m in grid])
    if not np.any(np.isfinite(s)):
        return float("nan"), float("nan")
    i = int(np.nanargmin(s))
    fine = np.linspace(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)], refine + 1)
    sf = np.array([s_of(m) for m in fine])
    j = int(np.nanargmin(sf))
    return (float(fine[j]), float(sf[j])) if sf[j] <= s[i] else (float(grid[i]), float(s[i]))
