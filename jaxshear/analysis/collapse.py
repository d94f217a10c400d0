"""Data collapse: the Houdayer-Hartmann quality S, the exponent that minimises it, and a
calibrated verdict against the split-half null (S of two halves of the same curves)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from jaxshear.analysis.fits import Fit, fit_linear, fit_power_law, mean_covariance
from jaxshear.analysis.report import CANNOT_DECIDE
from jaxshear.analysis.series import mean_sem, samples_at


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


COLLAPSES = "collapses"
DOES_NOT_COLLAPSE = "does not collapse"
ACCEPT_QUANTILE = 0.95  # S within the null's 95 % range: the curves collapse
REJECT_QUANTILE = 0.997  # S beyond the null's 99.7 %: they do not


@dataclass(frozen=True)
class CollapseTest:
    """S of the data against its split-half null: ``null`` holds S between two random
    halves of the same curves (pooled over the curves, weighted by their points), one
    value per split; the verdict is :data:`COLLAPSES` when S <= the null's 95 % point,
    :data:`DOES_NOT_COLLAPSE` when S > its 99.7 % point, else the cannot-decide word."""

    s: float
    points: int
    null: np.ndarray
    verdict: str

    @property
    def q95(self) -> float:
        return float(np.quantile(self.null, ACCEPT_QUANTILE)) if self.null.size else np.nan

    @property
    def q997(self) -> float:
        return float(np.quantile(self.null, REJECT_QUANTILE)) if self.null.size else np.nan

    def describe(self) -> str:
        """'S = 3.2 (n = 180 points; split-half null: 95 % 1.9, 99.7 % 2.8): does not
        collapse'."""
        return (
            f"S = {self.s:.3g} ({self.points} points; split-half null: 95 % {self.q95:.3g}, "
            f"99.7 % {self.q997:.3g}): {self.verdict}"
        )


def split_half_null(per_sample_curves, curve_of, splits: int = 200, seed: int = 0):
    """The distribution of S when the curves are known to collapse: for each split, the
    samples of each curve are divided into two random halves (one sample left out of an
    odd count), ``curve_of`` makes a curve of each half on the curve's own grid, and S
    (:func:`collapse_quality`) between the two halves is pooled over the curves (weighted
    by their points). The correlations along a curve are thus the data's own.

    per_sample_curves: sequence of (x, per_sample), per_sample (samples, points) on the
        grid x; curve_of(x, per_sample) -> (x, y, dy) in the collapse's variables (the
        same function that makes the data's curves). Curves with fewer than 4 samples
        are left out. Returns the pooled S of every split (nan-free), fixed by ``seed``."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(splits):
        total, count = 0.0, 0
        for x, ps in per_sample_curves:
            ps = np.asarray(ps)
            m = ps.shape[0]
            if m < 4:
                continue
            order = rng.permutation(m)
            half = m // 2
            a, b = ps[order[:half]], ps[order[half : 2 * half]]
            s, n = collapse_quality([curve_of(x, a), curve_of(x, b)])
            if n:
                total += s * n
                count += n
        if count:
            out.append(total / count)
    return np.asarray(out)


def curve_nulls(per_sample_curves, curve_of, splits: int = 200, seed: int = 0):
    """The split-half null of each curve on its own (:func:`split_half_null` of one curve,
    seed ``seed`` + the curve's index) with the curve's number of points (finite y and
    dy > 0 of ``curve_of`` on all samples), so that the null of any set of these curves is
    :func:`pooled_null` of theirs: each curve's halves are computed once, whichever
    collapse (over one parameter at one size, over sizes, over both) it enters."""
    out = []
    for j, (x, ps) in enumerate(per_sample_curves):
        null = split_half_null([(x, ps)], curve_of, splits=splits, seed=seed + j)
        _, y, dy = curve_of(x, ps)
        y, dy = np.asarray(y, dtype=float), np.asarray(dy, dtype=float)
        out.append((null, int(np.sum(np.isfinite(y) & np.isfinite(dy) & (dy > 0)))))
    return out


def pooled_null(nulls):
    """The null of a set of curves from their :func:`curve_nulls`: per split, the curves'
    S averaged with their numbers of points as weights (as :func:`split_half_null` pools
    them within one split; here the weights are the curves' points on all samples)."""
    w = np.array([n for _, n in nulls], dtype=float)
    return np.sum([null * k for (null, _), k in zip(nulls, w, strict=True)], axis=0) / w.sum()


def collapse_test(per_sample_curves, curve_of, splits: int = 200, seed: int = 0) -> CollapseTest:
    """S of the curves ``curve_of(x, per_sample)`` (one per size) with the verdict from
    the split-half null (:func:`split_half_null`, same arguments): "collapses" within the
    null's 95 % range, "does not collapse" beyond its 99.7 %, "cannot be decided from
    these data" between (or without a null: fewer than 4 samples in every curve)."""
    s, n = collapse_quality([curve_of(x, ps) for x, ps in per_sample_curves])
    null = split_half_null(per_sample_curves, curve_of, splits=splits, seed=seed)
    verdict = verdict_against(s, null)
    return CollapseTest(float(s), int(n), null, verdict)


def verdict_against(s: float, null) -> str:
    """The collapse verdict of a quality S against a null distribution of S."""
    null = np.asarray(null, dtype=float)
    if not np.isfinite(s) or null.size == 0:
        return CANNOT_DECIDE
    if s <= np.quantile(null, ACCEPT_QUANTILE):
        return COLLAPSES
    if s > np.quantile(null, REJECT_QUANTILE):
        return DOES_NOT_COLLAPSE
    return CANNOT_DECIDE


def log_curve(x, per_sample):
    """A curve maker for :func:`collapse_test`: (x, ln of the ensemble mean, its error
    dy / y), points with a positive mean only."""
    m, e = mean_sem(per_sample)
    x = np.asarray(x, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        keep = np.isfinite(m) & (m > 0) & np.isfinite(x)
        return x[keep], np.log(m[keep]), e[keep] / m[keep]


@dataclass(frozen=True)
class SizeDifferences:
    """How the curves of successive sizes differ, the test of a collapse with corrections:
    ``diff[i, j]`` = ln y(N_{i+1}) - ln y(N_i) at the scaled time ``taus[j]`` (``err`` its
    standard error), ``per_tau[j]`` the fit |diff| ~ N_i^z at one scaled time (None where
    the sign changes or there are fewer than 3 pairs), ``joint`` the fit ln |diff| = c_tau +
    z ln N_i over the scaled times of one sign (``joint_taus``), both with the full
    covariance (points of one size share samples; neighbouring differences share a size).
    A collapse with O(1/N) corrections has z = -1."""

    pairs: tuple
    taus: tuple
    diff: np.ndarray
    err: np.ndarray
    per_tau: tuple
    joint: Fit | None
    joint_taus: tuple


def size_differences(sizes, curves, taus, times) -> SizeDifferences | None:
    """:class:`SizeDifferences` of the curves of successive sizes.

    sizes: ascending; curves: per size (t, per_sample), per_sample (samples, points) of a
    positive quantity y; taus: the scaled times (labels); times: per size the times
    (same length as taus) at which y is compared, e.g. [tau * N for tau in taus]; each
    sample interpolated in log t there (:func:`~jaxshear.analysis.series.samples_at`).
    Sizes are independent; each size's points carry the covariance of its samples
    (:func:`~jaxshear.analysis.fits.mean_covariance`), turned into ln y. Scaled times
    without two finite samples at every size are dropped; None with fewer than two sizes,
    or a size with fewer than two complete samples or a mean <= 0."""
    ns = list(sizes)
    taus = list(taus)
    lys = [samples_at(t, ps, at) for (t, ps), at in zip(curves, times, strict=True)]
    ok = [j for j in range(len(taus)) if all(np.sum(np.isfinite(p[:, j])) >= 2 for p in lys)]
    if len(ns) < 2 or not ok:
        return None
    taus = tuple(taus[j] for j in ok)
    lys, means, blocks = [p[:, ok] for p in lys], [], []
    for ps in lys:
        ps = ps[np.all(np.isfinite(ps), axis=1)]
        if ps.shape[0] < 2:
            return None
        m = ps.mean(axis=0)
        if np.any(m <= 0):
            return None
        means.append(np.log(m))
        blocks.append(mean_covariance(ps) / np.outer(m, m))
    k, s = len(taus), len(ns)
    cov = np.zeros((s * k, s * k))
    for i, b in enumerate(blocks):
        cov[i * k : (i + 1) * k, i * k : (i + 1) * k] = b
    diff_op = np.zeros(((s - 1) * k, s * k))
    for i in range(s - 1):
        for j in range(k):
            diff_op[i * k + j, i * k + j] = -1.0
            diff_op[i * k + j, (i + 1) * k + j] = 1.0
    d = diff_op @ np.concatenate(means)
    cd = diff_op @ cov @ diff_op.T
    diff, err = d.reshape(s - 1, k), np.sqrt(np.diag(cd)).reshape(s - 1, k)
    ln_n = np.log(np.array(ns[:-1], dtype=float))
    per_tau, joint_taus = [], []
    for j in range(k):
        col = diff[:, j]
        one_sign = np.all(col > 0) or np.all(col < 0)
        if s - 1 < 3 or not one_sign:
            per_tau.append(None)
            continue
        idx = np.arange(s - 1) * k + j
        per_tau.append(fit_power_law(np.exp(ln_n), np.abs(col), cd[np.ix_(idx, idx)]))
        joint_taus.append(j)
    joint = None
    if joint_taus:
        idx = np.array([i * k + j for i in range(s - 1) for j in joint_taus])
        design = np.zeros((idx.size, len(joint_taus) + 1))
        for row, (i, j) in enumerate((i, j) for i in range(s - 1) for j in joint_taus):
            design[row, joint_taus.index(j)] = 1.0
            design[row, -1] = ln_n[i]
        names = [f"c{j}" for j in joint_taus] + ["z"]
        joint = fit_linear(
            design,
            np.log(np.abs(d[idx])),
            cd[np.ix_(idx, idx)] / np.outer(d[idx], d[idx]),
            names,
            form="ln |diff| = c_tau + z ln N",
        )
    return SizeDifferences(
        tuple(itertools.pairwise(ns)),
        taus,
        diff,
        err,
        tuple(per_tau),
        joint,
        tuple(taus[j] for j in joint_taus),
    )
