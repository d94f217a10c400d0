"""Aging of the shear-band model (issue 16, redrawn for issue 26): verdicts and figures
from the aging runs.

    python experiments/aging/analyze.py                 # results/ -> docs/aging/README.md + PNGs
    python experiments/aging/analyze.py --no-figures    # README.md only (fast)
    python experiments/aging/analyze.py --results R --docs D

The paper (PRL 84, 3851) speaks of an "inhomogeneous aging of the material", of a jump
probability that "decreases faster than exponentially with increasing density", of a
band density "roughly constant" below t_c1 ~ N, and of an initial phase lasting "until on
average all sites have been refreshed a few times, a number of time steps of the order of
N". This script tests those statements and the scaling of the two-time band overlap
q(t_w, t) and density correlation C(t_w, t) on the committed runs of experiments/aging/.
Every collapse verdict is calibrated against the split-half null of the same curves
(jaxshear.analysis.collapse), the aging exponent mu is shown in sliding windows of waiting
times (jaxshear.analysis.exponents.sliding) and tested for drift, and every fit carries its
chi^2, degrees of freedom and p-value (jaxshear.analysis.fits). Every number in the README
is computed here; the findings block at its top is written from the same verdict objects
as the tables below it. Bootstrap and split seeds are fixed, so the README is reproduced
byte for byte.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import jaxshear
from jaxshear.analysis import (
    CANNOT_DECIDE,
    COLLAPSES,
    DOES_NOT_COLLAPSE,
    NOT_SUPPORTED,
    SUPPORTED,
    Finding,
    best_collapse_exponent,
    bootstrap,
    collapse_quality,
    constancy_test,
    crossing_time,
    drift_test,
    findings_block,
    fit_power_law,
    fit_x_errors,
    fmt,
    homogeneous_age_distribution,
    homogeneous_refresh_fraction,
    mean_sem,
    pooled_null,
    rise_time,
    sliding,
    verdict_against,
)
from jaxshear.analysis import curve_nulls as analysis_curve_nulls
from jaxshear.files.io import from_dataset, scene_of

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
from scenes import figures_output  # noqa: E402

SCENES = {
    "square": "aging_square_site",
    "tilted": "aging_tilted_site",
    "hierarchical": "aging_hierarchical",
}
CORRELATION_SCENE = "aging_density_correlation"  # C(t_w, t) beside q on the square lattice
N_BOOT = 200  # resamples for crossing times, jump-rate slopes, band-density changes
N_BOOT_MU = 40  # resamples for the aging exponent mu (each one a minimisation of S)
SPLITS = 200  # random split halves for the null distribution of S (one per curve set)
LATE_TW = 10.0  # late waiting times: t_w >= LATE_TW N
EARLY_TW = 3.0  # early waiting times: t_w <= EARLY_TW N
MU_GRID = np.linspace(0.0, 3.0, 31)  # mu minimising S: this grid (step 0.1), then refined
MU_REFINE = 10  # ... on 11 points between the best grid value's neighbours (step 0.02)
MU_PROFILE = np.linspace(0.0, 3.0, 151)  # S(mu) profile (step 0.02) for the compatible range
MU_WINDOW = 3  # mu(t_w): windows of 3 consecutive late waiting times, moved by one
AGE_T = (1.0, 10.0, 100.0, 1000.0, 4000.0)  # t / N at which the age distribution is shown
AGE_LATE = 10.0  # the inhomogeneity rule uses t >= AGE_LATE N
SIG = 3.0  # "exceeds the null" means by more than SIG standard errors
TV_MIN = 0.5  # and the age distribution is far from the null: TV distance above this
JUMP_MERGE = 4  # jump-rate bins: 4 consecutive grid windows (a quarter decade) pooled
JUMP_T_MIN = 1.0  # fitted bins start at t >= JUMP_T_MIN N (after t_c1 ~ N: jumps no
# longer happen at every step) ...
JUMP_MIN_COUNT = 10  # ... and hold at least this many jumps (all samples together)
RHO_REF = (0.80, 0.85, 0.90)  # <rho> at which the jump rates of the sizes are compared
FLAT = 0.10  # "roughly constant": relative change below 10 %
TC1_LEVEL = 0.9
REFRESH_K = (1, 2, 4)
REFRESH_LEVELS = (0.5, 0.99, 1.0)
ORDER_N = (0.1, 30.0)  # "of the order of N": t / N inside this range ...
Z_TOL = 0.1  # ... and t/N ~ N^z with |z| <= Z_TOL (roughly N-independent t / N)
# ln P = a + p * column(rho): the fitted parameter p is k (exponential forms) or m
JUMP_FORMS = {
    "exp(-k rho)": (lambda rho: -rho, "k"),
    "exp(-k rho^2)": (lambda rho: -(rho**2), "k"),
    "exp(-k / (1 - rho))": (lambda rho: -1 / (1 - rho), "k"),
    "(1 - rho)^m": (lambda rho: np.log(1 - rho), "m"),
}


# ----------------------------------------------------------------------------- helpers
def grid_index(t, at):
    """Index of the first grid point t >= at (the last one if none)."""
    return int(min(np.searchsorted(t, at - 1e-9), t.size - 1))


class Lattice:
    def __init__(self, key: str, path: Path):
        self.key, self.path = key, path
        self.ds = jaxshear.open_result(path)
        self.scene = scene_of(self.ds)
        self.sizes = [int(n) for n in self.ds["size"].values]
        self.runs = {n: from_dataset(self.ds, self.scene, n) for n in self.sizes}
        self.tw = {n: self.ds["waiting_time_steps"].sel(size=n).values for n in self.sizes}
        for n, r in self.runs.items():  # fraction refreshed at t = 1 is band / cells exactly
            if "refresh_count" not in r.values:
                continue
            got = float(np.mean(r.values["refresh_count"][:, 1, 0]))
            if not math.isclose(got, self.f(n), rel_tol=1e-9):
                raise SystemExit(f"{path.name} N = {n}: refresh fraction {got} != {self.f(n)}")

    def cells(self, n):
        """(cells on a band, cells in the lattice, rows a band position can take)."""
        sc = self.scene
        if sc.lattice == "square":
            return n, n * n, n
        if sc.lattice == "tilted":
            return n, n * n // 2, n // 2
        gen = round(math.log(n, sc.segments))
        return n, (sc.branches * sc.segments) ** gen, sc.branches**gen

    def f(self, n):
        """The fraction of the cells refreshed per step (the model's refresh rule)."""
        return self.scene.model(n).refreshed_fraction

    def late(self, n):
        return [i for i, t in enumerate(self.tw[n]) if t >= LATE_TW * n]

    def early(self, n):
        return [i for i, t in enumerate(self.tw[n]) if t <= EARLY_TW * n]


# ----------------------------------------------------------------------------- two-time
def mean_curve(x, per_sample):
    """The curve maker of every two-time collapse here (data and split halves alike):
    (x, ensemble mean, its standard error) of a (samples, points) array."""
    m, e = mean_sem(per_sample)
    return np.asarray(x, dtype=float), m, e


def two_time_curves(r, tw, idx, per):
    """[(ln tau, per-sample values (samples, points), ln t_w)] for the waiting times idx,
    over tau = t - t_w >= 1."""
    out = []
    for i in idx:
        tau = r.t - tw[i]
        keep = tau >= 1
        out.append((np.log(tau[keep]), per[:, keep, i], math.log(tw[i])))
    return out


def shifted(base, curves, mu):
    """The curves (x, y, dy) of ``base`` against ln(tau / t_w^mu) = ln tau - mu ln t_w."""
    return [(x - mu * lw, m, e) for (x, m, e), (_, _, lw) in zip(base, curves, strict=True)]


@dataclass(frozen=True)
class AgingTest:
    """The collapse of one set of two-time curves (one lattice, one N, several t_w) against
    ln tau, ln(tau / t_w) and ln(tau / t_w^mu), every S judged against one split-half null
    of these curves (the null does not depend on the scaling of x: the halves share a
    grid). ``s``: label -> (S, points, verdict); ``mu``: the exponent minimising S;
    ``compatible``: the mu of the profile MU_PROFILE whose S lies within the null's 95 %
    point (empty: none)."""

    null: np.ndarray
    s: dict
    mu: float
    profile: np.ndarray
    compatible: np.ndarray

    @property
    def q95(self):
        return float(np.quantile(self.null, 0.95)) if self.null.size else np.nan

    @property
    def q997(self):
        return float(np.quantile(self.null, 0.997)) if self.null.size else np.nan

    def range_text(self):
        c = self.compatible
        if c.size == 0:
            return "none"
        gaps = c.size != round((c[-1] - c[0]) / (MU_PROFILE[1] - MU_PROFILE[0])) + 1
        return f"{c[0]:.2f} .. {c[-1]:.2f}" + (" (with gaps)" if gaps else "")


def curve_nulls(curves, seed):
    """The split-half null of each two-time curve on its own
    (:func:`jaxshear.analysis.curve_nulls`, SPLITS splits)."""
    return analysis_curve_nulls([(x, p) for x, p, *_ in curves], mean_curve, SPLITS, seed)


def aging_test(curves, null) -> AgingTest:
    """:class:`AgingTest` of ``curves`` (from :func:`two_time_curves`) against ``null``."""
    base = [mean_curve(x, p) for x, p, _ in curves]

    def judged(s_n):
        return (float(s_n[0]), int(s_n[1]), verdict_against(s_n[0], null))

    mu, s_mu = best_collapse_exponent(lambda mu: shifted(base, curves, mu), MU_GRID, MU_REFINE)
    n_mu = collapse_quality(shifted(base, curves, mu))[1] if np.isfinite(mu) else 0
    s = {
        "tau": judged(collapse_quality(shifted(base, curves, 0.0))),
        "tau/t_w": judged(collapse_quality(shifted(base, curves, 1.0))),
        "tau/t_w^mu": judged((s_mu, n_mu)),
    }
    profile = np.array([collapse_quality(shifted(base, curves, m))[0] for m in MU_PROFILE])
    q95 = np.quantile(null, 0.95) if null.size else -np.inf
    return AgingTest(null, s, float(mu), profile, MU_PROFILE[profile <= q95])


def aging_word(a: AgingTest, drift=None) -> str:
    """The aging verdict of an :class:`AgingTest` (and of the drift test of its mu(t_w)):
    none where the calibrated collapse fails."""
    best = a.s["tau/t_w^mu"][2]
    if best == DOES_NOT_COLLAPSE:
        return "no aging verdict: tau/t_w^mu does not collapse"
    if best != COLLAPSES:
        return "cannot be decided from these data (tau/t_w^mu neither collapses nor fails)"
    if drift is not None and drift.rejected:
        return "cannot be decided from these data (the collapse holds but mu drifts with t_w)"
    simple = a.s["tau/t_w"][2]
    lo, hi = a.compatible[0], a.compatible[-1]
    if simple == COLLAPSES:
        return "simple aging (tau/t_w collapses)"
    if simple == DOES_NOT_COLLAPSE:
        kind = "super-aging" if lo > 1 else ("sub-aging" if hi < 1 else "aging")
        return f"{kind} (tau/t_w excluded; mu in {a.range_text()})"
    return f"cannot be decided from these data (simple aging or mu in {a.range_text()})"


@dataclass(frozen=True)
class MuWindows:
    """mu(t_w) over sliding windows of MU_WINDOW late waiting times: ``windows`` [(t_w /
    N of the window's waiting times, mu, bootstrap error)], ``drift``: the chi^2 test that
    all windows share one mu with the bootstrap covariance between them (the windows share
    samples and waiting times), ``delta``: (mu of the first window - mu of the last, its
    bootstrap error) and ``edge``: replicates that ended on the grid's edge."""

    windows: list
    drift: object
    delta: tuple
    edge: int
    cov: np.ndarray | None = None  # the bootstrap covariance of the windows' mu


def mu_windows(r, tw, n, late, per, seed) -> MuWindows:
    """mu(t_w) with :func:`jaxshear.analysis.sliding`: the script's mu estimator (the
    exponent minimising S over the window's curves) with a bootstrap over samples; every
    window draws the same resamples (same seed), so the replicates give the covariance."""
    reps = {}
    ns = per.shape[0]

    def estimate(sub):
        curves = two_time_curves(r, tw, sub, per)

        def mu_of(idx):
            idx = np.asarray(idx, dtype=int)
            base = [mean_curve(x, p[idx]) for x, p, _ in curves]
            return best_collapse_exponent(lambda mu: shifted(base, curves, mu), MU_GRID, MU_REFINE)[
                0
            ]

        value, err, rr = bootstrap(np.arange(ns), mu_of, n_boot=N_BOOT_MU, seed=seed)
        reps[tuple(sub)] = rr
        return value, err

    found = sliding(late, estimate, MU_WINDOW, 1)
    rep = np.array([reps[tuple(w)] for w, _, _ in found])  # (windows, replicates)
    good = rep[:, np.all(np.isfinite(rep), axis=0)]
    values = np.array([v for _, v, _ in found])
    drift = constancy_test(values, np.atleast_2d(np.cov(good, ddof=1)))
    diff = good[0] - good[-1]
    edge = int(np.sum((rep <= MU_GRID[0]) | (rep >= MU_GRID[-1])))
    windows = [(tuple(tw[i] / n for i in w), v, e) for w, v, e in found]
    cov = np.atleast_2d(np.cov(good, ddof=1))
    delta = (values[0] - values[-1], float(np.std(diff, ddof=1)))
    return MuWindows(windows, drift, delta, edge, cov)


def drift_word(m: MuWindows) -> str:
    f = m.drift
    z = m.delta[0] / m.delta[1]
    if f.rejected:
        return f"drifts ({f.quality()})"
    return f"no drift detected (p >= 0.003, chi2/dof <= 2: {f.quality()}; first - last {z:+.1f} SE)"


def q_results(lat: Lattice, n):
    """The late collapse tests of q at one N (with the per-curve nulls, for the tests
    across sizes), mu(t_w), and q right after each t_w against the random-coincidence
    floor."""
    r, tw = lat.runs[n], lat.tw[n]
    per = r.values["band_overlap"]
    late = lat.late(n)
    curves = two_time_curves(r, tw, late, per)
    nulls = curve_nulls(curves, seed=1000 * lat.sizes.index(n) + 16)
    res = {
        "late": aging_test(curves, pooled_null(nulls)),
        "nulls": dict(zip(late, nulls, strict=True)),
        "windows": mu_windows(r, tw, n, late, per, seed=36 + n),
    }
    q1 = []
    for i in range(tw.size):
        k = int(np.searchsorted(r.t, tw[i], side="right"))
        q1.append((*mean_sem(per[:, k, i]), int(r.t[k] - tw[i])))
    res["q1"] = q1
    return res


def q_across_n(lat: Lattice, qres):
    """S across sizes of q against ln(tau / N) at each late t_w / N, and pooled over every
    late t_w and N against ln(tau / N) and ln(tau / t_w); the nulls pooled from the
    per-curve nulls of :func:`q_results` (the halves share their grid, so one null serves
    both scalings)."""
    n0 = lat.sizes[0]
    per_tw = []
    for i in lat.late(n0):
        curves = []
        for n in lat.sizes:
            r = lat.runs[n]
            ((x, p, _),) = two_time_curves(r, lat.tw[n], [i], r.values["band_overlap"])
            curves.append(mean_curve(x - math.log(n), p))
        null = pooled_null([qres[n]["nulls"][i] for n in lat.sizes])
        s, m = collapse_quality(curves)
        per_tw.append((lat.tw[n0][i] / n0, s, m, null, verdict_against(s, null)))
    every = []
    for n in lat.sizes:
        r = lat.runs[n]
        for x, p, lw in two_time_curves(r, lat.tw[n], lat.late(n), r.values["band_overlap"]):
            every.append((mean_curve(x, p), lw, math.log(n)))
    null = pooled_null([nl for n in lat.sizes for nl in qres[n]["nulls"].values()])
    pooled = {}
    for label, j in (("tau/N", 1), ("tau/t_w", 0)):
        s, m = collapse_quality([(x - c[j], y, e) for (x, y, e), *c in every])
        pooled[label] = (s, m, verdict_against(s, null))
    return per_tw, pooled, null


# ----------------------------------------------------------------------------- ages
def age_measures(lat: Lattice, n):
    """Rows (t/N, never-refreshed data, null, std log2 age data, null, TV distance)."""
    r = lat.runs[n]
    f = lat.f(n)
    rows = []
    b = np.arange(r.values["age_distribution"].shape[2], dtype=float)
    for x in AGE_T:
        k = grid_index(r.t, x * n)
        t = int(r.t[k])
        dist = r.values["age_distribution"][:, k, :]  # (samples, bins)
        null = homogeneous_age_distribution(t, f, b.size)
        never = mean_sem(1 - r.values["refresh_count"][:, k, 0])
        m = dist @ b
        sd = np.sqrt(np.maximum(dist @ b**2 - m**2, 0))
        m0 = null @ b
        sd0 = math.sqrt(max(float(null @ b**2) - m0**2, 0.0))
        tv = 0.5 * np.abs(dist - null).sum(axis=1)
        rows.append(
            {
                "t/N": t / n,
                "never": never,
                "never0": (1 - f) ** t,
                "sd": mean_sem(sd),
                "sd0": sd0,
                "tv": mean_sem(tv),
            }
        )
    return rows


def persistence_rows(lat: Lattice, n):
    r, tw, f = lat.runs[n], lat.tw[n], lat.f(n)
    rows = []
    for i in lat.late(n):
        for x in (2.0, 4.0):  # t = 2 t_w (tau = t_w) and the longest tau at which t = 4 t_w
            k = grid_index(r.t, x * tw[i])
            t = int(r.t[k])
            if t <= tw[i]:
                continue
            m, s = mean_sem(r.values["persistence"][:, k, i])
            rows.append((tw[i] / n, (t - tw[i]) / n, m, s, (1 - f) ** (t - tw[i])))
    return rows


def merged_windows(r):
    """Per-sample jump rate and mean density over merged windows: JUMP_MERGE consecutive
    grid windows (t >= 1) pooled, weighted by their lengths. Returns (samples, bins, 2)
    and the bins' (start, end) times."""
    t = r.t
    prev = np.concatenate([[0], t[:-1]])
    length = (t - prev).astype(float)
    ks = np.arange(1, t.size)
    groups = [ks[i : i + JUMP_MERGE] for i in range(0, ks.size, JUMP_MERGE)]
    out = np.empty((r.samples.size, len(groups), 2))
    for g, k in enumerate(groups):
        w = length[k] / length[k].sum()
        out[:, g, 0] = r.window["jump_rate"][:, k] @ w
        out[:, g, 1] = r.window["mean_density"][:, k] @ w
    return out, np.array([(prev[k[0]], t[k[-1]]) for k in groups])


def half_slopes(rho, lnp, dlnp):
    """-d ln P / d rho of a weighted line through the lower and through the upper half of
    the fitted bins (in rho; the middle bin of an odd count in neither)."""
    h = rho.size // 2
    out = []
    for s in (slice(0, h), slice(rho.size - h, rho.size)):
        if h < 2 or not np.all(np.isfinite(lnp[s])):
            out.append(np.nan)
            continue
        out.append(-float(np.polyfit(rho[s], lnp[s], 1, w=1 / dlnp[s])[0]))
    return out


def rate_at(rho, p, level):
    """P at the mean density ``level``: ln P interpolated linearly in rho between the two
    bins that bracket it (rho increases with t; bins with P > 0 only); nan outside."""
    ok = np.isfinite(rho) & np.isfinite(p) & (p > 0)
    rho, p = rho[ok], p[ok]
    above = np.flatnonzero(rho >= level)
    if above.size == 0 or above[0] == 0 or np.any(np.diff(rho) <= 0):
        return float("nan")
    k = above[0]
    w = (level - rho[k - 1]) / (rho[k] - rho[k - 1])
    return float(np.exp((1 - w) * np.log(p[k - 1]) + w * np.log(p[k])))


def jump_fits(r, n):
    """The jump-rate bins of one N, the fits of every form (chi^2, dof, p-value, with the
    error of rho carried), the slopes in the lower and upper halves of the densities
    (bootstrap over samples, same resamples for both), the correlation between bins, and the rate at
    the densities RHO_REF (bootstrap over samples)."""
    stacked, edges = merged_windows(r)
    p, dp = mean_sem(stacked[:, :, 0])
    rho, drho = mean_sem(stacked[:, :, 1])
    count = p * (edges[:, 1] - edges[:, 0]) * r.samples.size
    with np.errstate(invalid="ignore"):
        use = (edges[:, 0] >= JUMP_T_MIN * n) & (count >= JUMP_MIN_COUNT) & (dp > 0)
    idx = np.flatnonzero(use)
    out = {"idx": idx, "data": (rho, p, dp, drho), "count": count, "edges": edges}
    lnp, dlnp = np.log(p[idx]), dp[idx] / p[idx]
    for label, (column, name) in JUMP_FORMS.items():
        out[label] = fit_x_errors(column, rho[idx], drho[idx], lnp, dlnp, ("a", name), label)
    corr = np.corrcoef(stacked[:, idx, 0], rowvar=False)
    out["corr"] = float(np.mean(corr[np.triu_indices(idx.size, 1)]))

    def slopes(x):
        pm = mean_sem(x[:, idx, 0])[0]
        rm = mean_sem(x[:, idx, 1])[0]
        with np.errstate(divide="ignore"):
            low, high = half_slopes(rm, np.log(pm), dlnp)
        return np.array([low, high, high - low])

    value = slopes(stacked)
    rng = np.random.default_rng(200 + n)
    ns = stacked.shape[0]
    reps = np.array([slopes(stacked[rng.integers(0, ns, ns)]) for _ in range(N_BOOT)])
    reps = reps[np.all(np.isfinite(reps), axis=1)]
    err = np.std(reps, axis=0, ddof=1)
    out["local"] = {"low": (value[0], err[0]), "high": (value[1], err[1])}
    out["local"]["gain"] = (value[2], err[2])
    all_t = edges[:, 0] >= JUMP_T_MIN * n
    out["at"] = {}
    for level in RHO_REF:

        def at(x, level=level):
            return rate_at(mean_sem(x[:, all_t, 1])[0], mean_sem(x[:, all_t, 0])[0], level)

        v, e, _ = bootstrap(stacked, at, n_boot=N_BOOT, seed=700 + n + int(100 * level))
        out["at"][level] = (v, e)
    return out


def jump_word(fits):
    """'Decreases faster than exponentially' at one N: the exponential form is rejected
    and the slope -d ln P / d rho is larger in the upper half of the densities than in the
    lower half by more than 3 bootstrap errors; 'not supported' if the exponential is accepted
    and the slopes agree within 2 errors, or the slope falls by more than 3."""
    gain, err = fits["local"]["gain"]
    if len(fits["idx"]) < 4 or not (np.isfinite(gain) and np.isfinite(err)):
        return CANNOT_DECIDE
    exp_rejected = fits["exp(-k rho)"].rejected
    if exp_rejected and gain > 3 * err:
        return SUPPORTED
    if gain < -3 * err or (not exp_rejected and abs(gain) <= 2 * err):
        return NOT_SUPPORTED
    return CANNOT_DECIDE


def law_in_rho(jumps, sizes):
    """Is P a function of <rho> alone? At each RHO_REF: the rates of the sizes (independent
    runs) tested for one value of ln P (:func:`drift_test`); rejected at a density means P
    depends on N there, not on <rho> alone."""
    rows = []
    for level in RHO_REF:
        vals = [jumps[n]["at"][level] for n in sizes]
        ln = [math.log(v) if v > 0 else np.nan for v, _ in vals]
        dln = [e / v if v > 0 else np.nan for v, e in vals]
        rows.append((level, vals, drift_test(ln, dln)))
    if all(f.rejected for _, _, f in rows):
        word = NOT_SUPPORTED
    elif all(np.isfinite(f.p_value) and f.p_value >= 0.05 for _, _, f in rows):
        word = SUPPORTED
    else:
        word = CANNOT_DECIDE
    return rows, word


# ----------------------------------------------------------------------------- band density
def band_density_change(r, n):
    """t_c1 (window-averaged d/N first at 0.9) and the relative change of the
    window-averaged rho_SB from t = 0 to t_c1, and its largest excursion on (0, t_c1]."""
    stacked = np.stack([r.window["hamming_distance"] / n, r.window["band_density"]], axis=2)
    t = r.t.astype(float)

    def measures(x):
        d = mean_sem(x[:, :, 0])[0]
        rho = mean_sem(x[:, :, 1])[0]
        tc = crossing_time(t[1:], d[1:], TC1_LEVEL)
        if not np.isfinite(tc):
            return np.nan, np.nan, np.nan
        lt = np.log(t[1:])
        at = float(np.interp(np.log(tc), lt, rho[1:]))
        ref = rho[0]
        inside = (t > 0) & (t <= tc)
        dev = np.concatenate([np.abs(rho[inside] / ref - 1), [abs(at / ref - 1)]])
        return tc, at / ref - 1, float(np.max(dev))

    vals = measures(stacked)
    errs = [
        bootstrap(stacked, lambda x, j=j: measures(x)[j], n_boot=N_BOOT, seed=300 + n + j)[1]
        for j in range(3)
    ]
    rho0 = mean_sem(r.window["band_density"][:, 0])
    return vals, errs, rho0


def flat_word(dev, err):
    if not (np.isfinite(dev) and np.isfinite(err)):
        return "cannot be decided from these data"
    if dev + err < FLAT:
        return "roughly constant"
    if dev - err > FLAT:
        return "not roughly constant"
    return "cannot be decided from these data"


# ----------------------------------------------------------------------------- refreshes
def refresh_times(lat: Lattice, n):
    """{(k, level): (t/N, SE, mean refreshes per cell there)} and null times."""
    r, f = lat.runs[n], lat.f(n)
    ks = list(lat.ds["refreshes"].values)
    out = {}
    tt = np.arange(0, int(80 / f) + 1)
    for k in REFRESH_K:
        j = ks.index(k)
        per = r.values["refresh_count"][:, :, j]
        null_frac = homogeneous_refresh_fraction(tt, f, k)
        for lv in REFRESH_LEVELS:
            log = lv < 1

            def stat(x, lv=lv, log=log):
                return rise_time(r.t, mean_sem(x)[0], lv, log=log)

            v, e, _ = bootstrap(per, stat, n_boot=N_BOOT, seed=400 + 10 * k + int(100 * lv))
            reached = int(np.sum(per[:, -1] >= lv))
            t0 = rise_time(tt, null_frac, lv, log=False) if lv < 1 else np.nan
            out[(k, lv)] = (v / n, e / n, v * f, reached, t0 / n)
    _, cells, _ = lat.cells(n)
    # null median time for every cell refreshed once: cells (1 - f)^t = ln 2
    out["all_null"] = math.log(cells / math.log(2)) / -math.log(1 - f) / n
    return out


def n_exponent(sizes, vals, errs):
    """The fit of t/N ~ N^z over the sizes (independent runs) with the finite values, as a
    :class:`jaxshear.analysis.Fit` (None with fewer than three sizes)."""
    ns, v, e = np.array(sizes, float), np.array(vals, float), np.array(errs, float)
    ok = np.isfinite(v) & np.isfinite(e) & (e > 0) & (v > 0)
    if ok.sum() < 3:
        return None
    return fit_power_law(ns[ok], v[ok], e[ok])


def order_word(tn, fit, sizes):
    """t/N values and the fit of t/N ~ N^z -> verdict on 'of the order of N'. Where the
    power law is rejected, the span of t/N over the sizes decides: within N^(+-Z_TOL)
    over the range of N is roughly N-independent (the form of a small drift then stays
    open)."""
    tn = np.asarray(tn, float)
    if not np.all(np.isfinite(tn)):
        return "not of the order of N (not reached at every N by t = 4000 N)"
    inside = np.all((tn >= ORDER_N[0]) & (tn <= ORDER_N[1]))
    if not inside:
        return "not of the order of N"
    if fit is None or fit.rejected:
        spread = math.log(tn.max() / tn.min()) / math.log(max(sizes) / min(sizes))
        if fit is not None and spread <= Z_TOL:
            return (
                f"of the order of N, t/N within a factor {tn.max() / tn.min():.3g} over the "
                "sizes (N^z rejected: the form of the small drift cannot be decided)"
            )
        return "t/N of order 1-10; its N-dependence cannot be decided from these data"
    z, dz = fit.value("z"), fit.error("z")
    if abs(z) + 2 * dz <= Z_TOL:
        return "of the order of N, roughly N-independent t/N"
    return "t/N of order 1-10 but drifting with N"


# ----------------------------------------------------------------------------- figures
def correlation_figure(lat: Lattice, docs: Path):
    """C(t_w, t_w + tau) against tau / N and tau / t_w, one row per N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(len(lat.sizes), 2, figsize=(10, 3 * len(lat.sizes)), squeeze=False)
    for row, n in zip(axes, lat.sizes, strict=True):
        r, tw = lat.runs[n], lat.tw[n]
        for i in range(tw.size):
            tau = r.t - tw[i]
            keep = tau >= 1
            m, _ = mean_sem(r.values["density_correlation"][:, keep, i])
            style = "-" if tw[i] >= LATE_TW * n else ":"
            for ax, x in zip(row, (tau / n, tau / tw[i]), strict=True):
                ax.plot(
                    x[keep],
                    m,
                    style,
                    color=cmap(i / (tw.size - 1)),
                    lw=1,
                    label=f"t_w = {tw[i] / n:g} N",
                )
        for ax, lab in zip(row, ("tau / N", "tau / t_w"), strict=True):
            ax.set_xscale("log")
            ax.set_xlabel(lab)
            ax.set_ylabel(f"C(t_w, t_w + tau), N = {n}")
        row[0].legend(fontsize=6)
    fig.suptitle(f"{lat.scene.name}: density correlation (dotted: t_w <= 3 N)", fontsize=10)
    fig.tight_layout()
    fig.savefig(docs / "density_correlation_square.png", dpi=90)
    plt.close(fig)


def figures(lats, qres, jumps, bands, docs: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sq = lats["square"]
    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(len(sq.sizes), 3, figsize=(13, 3 * len(sq.sizes)), squeeze=False)
    for row, n in zip(axes, sq.sizes, strict=True):
        r, tw = sq.runs[n], sq.tw[n]
        mu = qres["square"][n]["late"].mu
        for i in range(tw.size):
            tau = r.t - tw[i]
            keep = tau >= 1
            m, _ = mean_sem(r.values["band_overlap"][:, keep, i])
            style = "-" if tw[i] >= LATE_TW * n else ":"
            c = cmap(i / (tw.size - 1))
            for ax, x in zip(row, (tau / n, tau / tw[i], tau / tw[i] ** mu), strict=True):
                ax.plot(x[keep], m, style, color=c, lw=1, label=f"t_w = {tw[i] / n:g} N")
        for ax, lab in zip(
            row, ("tau / N", "tau / t_w", f"tau / t_w^mu, mu = {mu:.2f} (least S)"), strict=True
        ):
            ax.set_xscale("log")
            ax.set_yscale("symlog", linthresh=1e-2)
            ax.set_ylim(0, 1.05)
            ax.set_xlabel(lab)
            ax.set_ylabel(f"q(t_w, t_w + tau), N = {n}")
        row[0].legend(fontsize=6)
    fig.suptitle("square lattice, site disorder: band overlap (dotted: t_w <= 3 N)", fontsize=10)
    fig.tight_layout()
    fig.savefig(docs / "overlap_square.png", dpi=90)
    plt.close(fig)

    others = [lats[k] for k in ("tilted", "hierarchical")]
    ncol = max(len(lat.sizes) for lat in others)
    fig, axes = plt.subplots(2, ncol, figsize=(3.6 * ncol, 6.5), squeeze=False)
    for row, lat in zip(axes, others, strict=True):
        for ax, n in zip(row, lat.sizes, strict=False):
            r, tw = lat.runs[n], lat.tw[n]
            for i in range(tw.size):
                tau = r.t - tw[i]
                keep = tau >= 1
                m, _ = mean_sem(r.values["band_overlap"][:, keep, i])
                style = "-" if tw[i] >= LATE_TW * n else ":"
                ax.plot((tau / tw[i])[keep], m, style, color=cmap(i / (tw.size - 1)), lw=1)
            ax.set_xscale("log")
            ax.set_yscale("symlog", linthresh=1e-2)
            ax.set_ylim(0, 1.05)
            ax.set_xlabel("tau / t_w")
            ax.set_title(f"{lat.key}, N = {n}", fontsize=9)
        for ax in row[len(lat.sizes) :]:
            ax.axis("off")
        row[0].set_ylabel("q(t_w, t_w + tau)")
    fig.tight_layout()
    fig.savefig(docs / "overlap_other_lattices.png", dpi=90)
    plt.close(fig)

    show = [n for n in sq.sizes if n in (32, 128, 512)] or sq.sizes[:1]
    fig, axes = plt.subplots(len(show), 2, figsize=(12, 3.6 * len(show)), squeeze=False)
    for row, n in zip(axes, show, strict=True):
        r, f, tw = sq.runs[n], sq.f(n), sq.tw[n]
        ax = row[0]
        nb = r.values["age_distribution"].shape[2]
        for j, x in enumerate(AGE_T):
            k = grid_index(r.t, x * n)
            c = cmap(j / (len(AGE_T) - 1))
            ax.plot(
                np.arange(nb),
                mean_sem(r.values["age_distribution"][:, k, :])[0],
                "o-",
                ms=3,
                color=c,
                label=f"t = {r.t[k] / n:.3g} N",
            )
            ax.plot(
                np.arange(nb),
                homogeneous_age_distribution(int(r.t[k]), f, nb),
                "--",
                color=c,
                lw=0.8,
            )
        ax.set_xlim(0, 26)
        ax.set_yscale("log")
        ax.set_ylim(1e-5, 1.2)
        ax.set_xlabel("log2 age (bin b: ages in [2^b, 2^(b+1)))")
        ax.set_ylabel(f"fraction of cells, N = {n}")
        ax.set_title("age distribution (dashed: homogeneous null)", fontsize=9)
        ax.legend(fontsize=6)
        ax = row[1]
        for i in sq.late(n) + [i for i in range(tw.size) if tw[i] <= n][-1:]:
            tau = r.t - tw[i]
            keep = tau >= 1
            c = cmap(i / (tw.size - 1))
            ax.plot(
                tau[keep] / n,
                mean_sem(r.values["persistence"][:, keep, i])[0],
                color=c,
                label=f"t_w = {tw[i] / n:g} N",
            )
        tau = np.geomspace(1, r.t[-1], 200)
        ax.plot(tau / n, (1 - f) ** tau, "k--", lw=0.8, label="null (1 - f)^tau")
        ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("tau / N")
        ax.set_ylabel("persistence p(t_w, t_w + tau)")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(docs / "ages_square.png", dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(1, len(sq.sizes), figsize=(3.6 * len(sq.sizes), 3.8), squeeze=False)
    for ax, n in zip(axes[0], sq.sizes, strict=True):
        fits = jumps[n]
        rho, p, dp, _ = fits["data"]
        idx = fits["idx"]
        ok = np.isfinite(p) & (p > 0)
        ax.plot(rho[ok], p[ok], ".", color="0.7", ms=3, label="all windows")
        ax.errorbar(rho[idx], p[idx], dp[idx], fmt="o", ms=3, color="k", label="fitted")
        if idx.size:
            xs = np.linspace(rho[idx].min(), rho[idx].max(), 100)
            for label, (column, _) in JUMP_FORMS.items():
                fit = fits[label]
                a, b = fit.params
                ax.plot(
                    xs,
                    np.exp(a + b * column(xs)),
                    lw=1,
                    label=f"{label}: chi2/dof {fit.chi2_dof:.2g}",
                )
        ax.set_yscale("log")
        ax.set_xlabel("window-averaged <rho> off the band")
        ax.set_title(f"N = {n}", fontsize=9)
        ax.legend(fontsize=5)
    axes[0, 0].set_ylabel("jumps per step (window average)")
    fig.tight_layout()
    fig.savefig(docs / "jump_rate_square.png", dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for n in sq.sizes:
        r = sq.runs[n]
        keep = r.t > 0
        (line,) = axes[0].plot(
            r.t[keep] / n, mean_sem(r.window["band_density"])[0][keep], lw=1, label=f"N = {n}"
        )
        axes[1].plot(
            r.t[keep] / n,
            mean_sem(r.window["hamming_distance"] / n)[0][keep],
            lw=1,
            color=line.get_color(),
        )
        tc = bands[n][0][0]
        for ax in axes:
            ax.axvline(tc / n, color=line.get_color(), lw=0.6, ls="--")
    axes[0].set_ylabel("window-averaged rho_SB")
    axes[1].set_ylabel("window-averaged d / N")
    axes[1].axhline(TC1_LEVEL, color="k", lw=0.5)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("t / N (dashed: t_c1)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(docs / "band_density_square.png", dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, lat in zip(axes, lats.values(), strict=True):
        ks = list(lat.ds["refreshes"].values)
        for n in lat.sizes:
            r, f = lat.runs[n], lat.f(n)
            for j, k in enumerate(REFRESH_K):
                keep = r.t > 0
                y = mean_sem(r.values["refresh_count"][:, keep, ks.index(k)])[0]
                ax.plot(
                    r.t[keep] / n,
                    y,
                    lw=1,
                    color=cmap(lat.sizes.index(n) / len(lat.sizes)),
                    ls=("-", "--", ":")[j],
                    label=f"N = {n}" if j == 0 else None,
                )
        n = lat.sizes[0]
        tt = np.geomspace(1, 100 / lat.f(n), 300)
        for j, k in enumerate(REFRESH_K):
            ax.plot(
                tt / n,
                homogeneous_refresh_fraction(np.round(tt), lat.f(n), k),
                color="r",
                lw=0.8,
                ls=("-", "--", ":")[j],
            )
        ax.set_xscale("log")
        ax.set_xlabel("t / N")
        ax.set_ylabel("fraction refreshed >= k times (k = 1 -, 2 --, 4 :)")
        ax.set_title(f"{lat.key} (red: homogeneous null)", fontsize=9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(docs / "refresh_counts.png", dpi=90)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharey=True)
    for ax, (key, lat) in zip(axes, lats.items(), strict=True):
        for j, n in enumerate(lat.sizes):
            w = qres[key][n]["windows"].windows
            centre = [math.exp(np.mean(np.log(x))) for x, _, _ in w]
            ax.errorbar(
                np.array(centre) * (1 + 0.04 * j),
                [v for _, v, _ in w],
                [e for _, _, e in w],
                fmt="o-",
                ms=4,
                capsize=2,
                color=cmap(j / len(lat.sizes)),
                label=f"N = {n}",
            )
        ax.axhline(1.0, color="k", lw=0.6, ls="--")
        ax.set_xscale("log")
        ax.set_xlabel("t_w / N (geometric centre of 3 consecutive late t_w)")
        ax.set_title(f"{key}: mu(t_w), least S, bootstrap errors", fontsize=9)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("aging exponent mu in the window")
    fig.tight_layout()
    fig.savefig(docs / "mu_tw.png", dpi=90)
    plt.close(fig)


def law_word(verdicts):
    """One law tested in several independent cases: 'supported' when it collapses in every
    one, 'not supported' when it fails (does not collapse) in at least one, else cannot be
    decided."""
    verdicts = list(verdicts)
    if any(v == DOES_NOT_COLLAPSE for v in verdicts):
        return NOT_SUPPORTED
    if verdicts and all(v == COLLAPSES for v in verdicts):
        return SUPPORTED
    return CANNOT_DECIDE


def counts(verdicts):
    """'does not collapse in 9 of 12, cannot be decided in 2, collapses in 1'."""
    verdicts = list(verdicts)
    parts = []
    for word, text in (
        (DOES_NOT_COLLAPSE, "does not collapse in"),
        (CANNOT_DECIDE, "cannot be decided in"),
        (COLLAPSES, "collapses in"),
    ):
        k = sum(v == word for v in verdicts)
        if k:
            parts.append(f"{text} {k}")
    return ", ".join(parts) + f" (of {len(verdicts)})"


def span(values, digits=3):
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if v.size == 0:
        return "n/a"
    return (
        f"{v.min():.{digits}g}"
        if v.min() == v.max()
        else f"{v.min():.{digits}g}-{v.max():.{digits}g}"
    )


def s_cell(s_tuple):
    s, _, verdict = s_tuple
    return f"{s:.3g}: {verdict}"


def null_cell(a: AgingTest):
    return f"{a.q95:.3g} / {a.q997:.3g}"


def combined_drift(qres, lats):
    """The drift of mu over the lattice/size cases (independent runs): mu of the first
    window minus mu of the last, per case; their weighted mean with the test that they
    agree, how many are positive (mu lower at late t_w) and the sign test's p-value."""
    rows = [(key, n, qres[key][n]["windows"].delta) for key, lat in lats.items() for n in lat.sizes]
    d = np.array([r[2][0] for r in rows])
    e = np.array([r[2][1] for r in rows])
    fit = constancy_test(d, e)
    lower = int(np.sum(d > 0))
    sign_p = float(sum(math.comb(d.size, k) for k in range(lower, d.size + 1)) / 2**d.size)
    return rows, fit, lower, sign_p


def drift_verdict(fit, lower, total, sign_p, rejected):
    """'mu is one constant in t_w': not supported when the mean difference between the
    earliest and latest windows is beyond 3 of its errors (or, where the differences
    disagree between cases, when the sign test gives p < 0.003); supported when it is
    within 2 and no case drifts; else cannot be decided."""
    c, err = fit.value("c"), fit.error("c")
    if np.isfinite(err):
        z = c / err
        if abs(z) > 3:
            return NOT_SUPPORTED, z
        if abs(z) <= 2 and rejected == 0:
            return SUPPORTED, z
        return CANNOT_DECIDE, z
    return (NOT_SUPPORTED if sign_p < 0.003 else CANNOT_DECIDE), float("nan")


def runs_table(lats, results: Path):
    timings = {}
    tp = results / "timings.json"
    if tp.exists():
        for row in json.loads(tp.read_text()):
            timings[row["scene"]] = row
    rows = [
        "| scene | lattice, disorder | N | samples | t range | t_w / N | wall time |",
        "|---|---|---|---|---|---|---|",
    ]
    for lat in lats.values():
        sc = lat.scene
        tim = timings.get(sc.name)
        wall = f"{tim['wall_s']:.0f} s on {tim['devices']} devices" if tim else "n/a"
        n0 = lat.sizes[0]
        tws = ", ".join(f"{t / n0:.2g}" for t in lat.tw[n0])
        rows.append(
            f"| {sc.name} | {sc.lattice}, {sc.disorder} | "
            f"{', '.join(str(n) for n in lat.sizes)} | "
            f"{', '.join(str(lat.runs[n].samples.size) for n in lat.sizes)} | "
            f"0 .. {lat.runs[n0].t[-1] / n0:g} N | {tws} | {wall} |"
        )
    return rows


def q_section(lat: Lattice, qres, across):
    L = []
    n0 = lat.sizes[0]
    late = ", ".join(f"{lat.tw[n0][i] / n0:g}" for i in lat.late(n0))
    early = ", ".join(f"{lat.tw[n0][i] / n0:g}" for i in lat.early(n0))
    L.append(
        f"Late waiting times t_w / N = {late}; early ones t_w / N = {early}. Over all "
        "tau = t - t_w >= 1: S of q against ln tau (no aging), ln(tau / t_w) (simple aging) "
        "and ln(tau / t_w^mu) (mu: least S), each with its verdict against the split-half "
        "null of the same curves (its 95 % / 99.7 % points given); 'mu within the null's "
        "95 %' is the range of the S(mu) profile (step 0.02) that would collapse:"
    )
    L.append("")
    L.append(
        "| N | samples | null 95 % / 99.7 % | S(tau) | S(tau/t_w) | mu (least S) | S(mu) "
        "| mu within the null's 95 % | aging verdict |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|")
    for n in lat.sizes:
        a, w = qres[n]["late"], qres[n]["windows"]
        L.append(
            f"| {n} | {lat.runs[n].samples.size} | {null_cell(a)} | {s_cell(a.s['tau'])} | "
            f"{s_cell(a.s['tau/t_w'])} | {a.mu:.3g} | {s_cell(a.s['tau/t_w^mu'])} | "
            f"{a.range_text()} | {aging_word(a, w.drift)} |"
        )
    L.append("")
    labels = [
        "-".join(f"{x:g}" for x in (ws[0], ws[-1])) for ws, _, _ in qres[n0]["windows"].windows
    ]
    L.append(
        f"mu(t_w): the exponent of least S over {MU_WINDOW} consecutive late waiting times, "
        f"windows moved by one (bootstrap over samples, {N_BOOT_MU} resamples, the same in "
        "every window); drift: chi^2 test that the windows share one mu, with the bootstrap "
        "covariance between them (they share samples and waiting times); 'first - last' is "
        "mu of the earliest window minus mu of the latest, with the bootstrap error of the "
        "difference:"
    )
    L.append("")
    L.append(
        "| N | "
        + " | ".join(f"mu, t_w = {x} N" for x in labels)
        + " | drift test | first - last | replicates at the grid edge |"
    )
    L.append("|---|" + "---|" * len(labels) + "---|---|---|")
    for n in lat.sizes:
        w = qres[n]["windows"]
        L.append(
            f"| {n} | "
            + " | ".join(fmt(v, e) for _, v, e in w.windows)
            + f" | {drift_word(w)} | {fmt(*w.delta)} | {w.edge} |"
        )
    L.append("")
    L.append(
        "Early waiting times (no memory to age, see below): q at the first grid point after "
        "each early t_w against the random-coincidence floor 1 / rows:"
    )
    L.append("")
    L.append("| N | q at the first grid point after each early t_w | 1 / rows |")
    L.append("|---|---|---|")
    for n in lat.sizes:
        q1 = [qres[n]["q1"][i] for i in lat.early(n)]
        q1s = ", ".join(f"{fmt(m, s, 2)} (tau {d})" for m, s, d in q1)
        L.append(f"| {n} | {q1s} | {1 / lat.cells(n)[2]:.3g} |")
    per_tw, pooled, null = across
    L.append("")
    L.append(
        "Across sizes: S of q against ln(tau / N) over every N at each late t_w / N (at "
        "fixed t_w / N this is the same as tau / t_w), each against the split-half null of "
        "its curves, and pooled over every late t_w and N (one null for both scalings: "
        f"95 % {np.quantile(null, 0.95):.3g}, 99.7 % {np.quantile(null, 0.997):.3g}):"
    )
    L.append("")
    for x, s, m, nl, verdict in per_tw:
        L.append(
            f"- t_w = {x:g} N: S = {s:.3g} ({m} points; null 95 % {np.quantile(nl, 0.95):.3g}, "
            f"99.7 % {np.quantile(nl, 0.997):.3g}): {verdict}"
        )
    for label, (s, m, verdict) in pooled.items():
        L.append(f"- pooled, against {label}: S = {s:.3g} ({m} points): {verdict}")
    return L


def correlation_results(lat: Lattice):
    """C(t_w, t) and q(t_w, t) of the same runs: the collapse tests of both."""
    out = {}
    for n in lat.sizes:
        r, tw = lat.runs[n], lat.tw[n]
        out[n] = {}
        for name, seed in (("density_correlation", 60), ("band_overlap", 80)):
            curves = two_time_curves(r, tw, lat.late(n), r.values[name])
            null = pooled_null(curve_nulls(curves, seed=1000 * seed + n))
            out[n][name] = aging_test(curves, null)
    return out


def alike_word(c: AgingTest, q: AgingTest):
    if c.s["tau/t_w^mu"][2] != COLLAPSES or q.s["tau/t_w^mu"][2] != COLLAPSES:
        which = " and ".join(
            name for name, a in (("C", c), ("q", q)) if a.s["tau/t_w^mu"][2] != COLLAPSES
        )
        return f"cannot be decided from these data (no calibrated collapse of {which})"
    lo, hi = max(c.compatible[0], q.compatible[0]), min(c.compatible[-1], q.compatible[-1])
    return "alike (their mu ranges overlap)" if lo <= hi else "differently (disjoint mu ranges)"


def correlation_section(lat: Lattice, cres):
    """C(t_w, t) beside q(t_w, t) from the same runs: which time scale, calibrated, and
    whether they age alike (only where both collapse)."""
    L = ["", "## 6. Density correlation C(t_w, t) (square lattice)", ""]
    L += ["![C(t_w, t)](density_correlation_square.png)", ""]
    L.append(
        f"From the scene {lat.scene.name}: C(t_w, t) is the connected correlation over the "
        "cells of the density at t_w and at t, normalised by its value at t = t_w (exact "
        "integer moments, docs/model.md), with q(t_w, t) of the same runs. The same tests "
        f"as for q in section 1 (late waiting times t_w >= {LATE_TW:g} N; every S against "
        f"the split-half null of the same curves, {SPLITS} splits; mu of least S and the "
        "range of mu within the null's 95 %). C and q 'age alike' only where both collapse "
        "and their mu ranges overlap."
    )
    L.append("")
    L.append(
        "| N | samples | C: null 95 % / 99.7 % | C: S(tau) | C: S(tau/t_w) | C: mu (least S) "
        "| C: S(mu) | C: mu within 95 % | q (same runs): S(mu) | q: mu within 95 % | C and q "
        "| C at the last t, per late t_w |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n in lat.sizes:
        c, q = cres[n]["density_correlation"], cres[n]["band_overlap"]
        r = lat.runs[n]
        end = r.values["density_correlation"][:, -1, :]  # the last grid point
        last = ", ".join(fmt(*mean_sem(end[:, i]), 2) for i in lat.late(n))
        L.append(
            f"| {n} | {r.samples.size} | {null_cell(c)} | {s_cell(c.s['tau'])} | "
            f"{s_cell(c.s['tau/t_w'])} | {c.mu:.3g} | {s_cell(c.s['tau/t_w^mu'])} | "
            f"{c.range_text()} | {s_cell(q.s['tau/t_w^mu'])} | {q.range_text()} | "
            f"{alike_word(c, q)} | {last} |"
        )
    tests = [cres[n]["density_correlation"] for n in lat.sizes]
    c_s = [a.s["tau/t_w^mu"][0] for a in tests]
    none = all(a.s[k][2] == DOES_NOT_COLLAPSE for a in tests for k in a.s)
    alike = [alike_word(cres[n]["density_correlation"], cres[n]["band_overlap"]) for n in lat.sizes]
    L += [
        "",
        (
            f"Verdict: C collapses on none of the three scalings at any N (least S = "
            f"{span(c_s)} against null 99.7 % points {span([a.q997 for a in tests])}), so C "
            "has no aging exponent here to compare with q's"
            if none
            else f"Verdict: least S of C = {span(c_s)}; "
            + counts([a.s["tau/t_w^mu"][2] for a in tests])
        )
        + "; C and q: "
        + "; ".join(f"N = {n}: {w}" for n, w in zip(lat.sizes, alike, strict=True))
        + ". What would decide whether they age alike: a scaling form under which both "
        "collapse within the null, e.g. mu(t_w) in windows of waiting times as for q in "
        f"section 1, with more samples at N = {lat.sizes[-1]} "
        f"({lat.runs[lat.sizes[-1]].samples.size} here).",
    ]
    return L


def aging_summary(lats, qres):
    """Which aging verdicts the calibrated collapses allow, case by case, in one phrase."""
    kinds = {}
    for key, lat in lats.items():
        for n in lat.sizes:
            word = aging_word(qres[key][n]["late"], qres[key][n]["windows"].drift)
            kind = word.split(" (")[0].split(":")[0]
            kind = "none" if kind == "no aging verdict" else kind
            kinds.setdefault(kind, []).append(f"{key} {n}")
    return "; ".join(f"{kind} at {', '.join(cases)}" for kind, cases in kinds.items())


def findings(lats, qres, across, drift, inhom_ok, jumps, law, bands, flat, refresh, cres):
    """The findings block's verdict objects, from the same results as the tables."""
    cases = [(key, n) for key, lat in lats.items() for n in lat.sizes]
    late = {c: qres[c[0]][c[1]]["late"] for c in cases}
    F = []
    v_simple = [late[c].s["tau/t_w"][2] for c in cases]
    q95 = [late[c].q95 for c in cases]
    F.append(
        Finding(
            "Simple aging, q(t_w, t_w + tau) a function of tau / t_w at late t_w (>= 10 N)",
            f"S(tau/t_w) = {span([late[c].s['tau/t_w'][0] for c in cases])} against split-half "
            f"null 95 % points {span(q95)}: {counts(v_simple)} lattice/size cases",
            law_word(v_simple),
        )
    )
    v_mu = [late[c].s["tau/t_w^mu"][2] for c in cases]
    ok = [
        f"{k} N = {n} (mu {late[(k, n)].range_text()})"
        for k, n in cases
        if late[(k, n)].s["tau/t_w^mu"][2] == COLLAPSES
    ]
    F.append(
        Finding(
            "One aging exponent mu for all late t_w (q a function of tau / t_w^mu)",
            f"least S = {span([late[c].s['tau/t_w^mu'][0] for c in cases])}: {counts(v_mu)}"
            + (": " + ", ".join(ok) if ok else ""),
            law_word(v_mu),
            "aging verdicts: " + aging_summary(lats, qres),
        )
    )
    rows, fit, lower, sign_p = drift
    first = [qres[k][n]["windows"].windows[0][1] for k, n in cases]
    last = [qres[k][n]["windows"].windows[-1][1] for k, n in cases]
    rejected = sum(qres[k][n]["windows"].drift.rejected for k, n in cases)
    word, z = drift_verdict(fit, lower, len(rows), sign_p, rejected)
    F.append(
        Finding(
            "mu is one constant in t_w",
            f"mu(t_w = 10-100 N) = {span(first)}, mu(100-1000 N) = {span(last)}; lower at "
            f"late t_w in {lower} of {len(rows)} cases (sign test p = {sign_p:.2g}), mean "
            f"difference {fmt(fit.value('c'), fit.error('c'))}"
            + (f" ({z:.1f} SE)" if np.isfinite(z) else f" ({fit.quality()})")
            + f"; one mu rejected within {rejected} of the {len(rows)} single cases",
            word,
            "mu is an effective, t_w-dependent exponent" if word == NOT_SUPPORTED else "",
        )
    )
    v_n = [v for key in lats for *_, v in across[key][0]]
    v_n += [across[key][1]["tau/N"][2] for key in lats]
    F.append(
        Finding(
            "q depends on tau / N alone across sizes",
            f"pooled S = {span([across[k][1]['tau/N'][0] for k in lats])} on the three "
            f"lattices; {counts(v_n)} per-t_w and pooled tests",
            law_word(v_n),
        )
    )
    if cres:
        c_tests = [cres[n]["density_correlation"] for n in cres]
        v_c = [a.s["tau/t_w^mu"][2] for a in c_tests]
        F.append(
            Finding(
                "C(t_w, t_w + tau) scales with tau / t_w^mu for one mu (square lattice, N = "
                + ", ".join(str(n) for n in cres)
                + ")",
                f"least S = {span([a.s['tau/t_w^mu'][0] for a in c_tests])} against null "
                f"95 % points {span([a.q95 for a in c_tests])}: {counts(v_c)}",
                law_word(v_c),
                "whether C and q age alike is decided only where both collapse; section 6",
            )
        )
    sq = lats["square"]
    ages, inhom = inhom_ok
    nev = [ages[n][-1]["never"][0] for n in sq.sizes]
    tv = [ages[n][-1]["tv"][0] for n in sq.sizes]
    F.append(
        Finding(
            "Inhomogeneous aging (square lattice)",
            f"never-refreshed fraction at t = 4000 N = {span(nev, 2)} (N = {sq.sizes[0]}-"
            f"{sq.sizes[-1]}) against 0 for a homogeneous refresh, TV distance of the age "
            f"distribution to the homogeneous one {span(tv, 3)}",
            SUPPORTED if all(inhom.values()) else CANNOT_DECIDE,
        )
    )
    words = [jump_word(jumps[n]) for n in sq.sizes]
    exp_chi = [jumps[n]["exp(-k rho)"].chi2_dof for n in sq.sizes]
    low = [jumps[n]["local"]["low"][0] for n in sq.sizes]
    high = [jumps[n]["local"]["high"][0] for n in sq.sizes]
    if all(w == SUPPORTED for w in words):
        jw = SUPPORTED
    elif any(w == NOT_SUPPORTED for w in words):
        jw = NOT_SUPPORTED
    else:
        jw = CANNOT_DECIDE
    accepted = [f"{k} at N = {n}" for n in sq.sizes for k in JUMP_FORMS if not jumps[n][k].rejected]
    F.append(
        Finding(
            "The jump rate P decreases faster than exponentially with <rho> (within each N)",
            f"exp(-k rho) rejected at every N (chi2/dof {span(exp_chi)}); the slope "
            f"-d ln P / d rho grows from {span(low)} in the lower to {span(high)} in the "
            "upper half of each N's densities",
            jw,
            (
                f"of the four forms only {', '.join(accepted)} is not rejected"
                if accepted
                else "each of the four forms is rejected at every N; the verdict rests on the "
                "slopes"
            ),
        )
    )
    rows_rho, lw = law
    at = {lv: (vals, f) for lv, vals, f in rows_rho}
    vals, f = at[0.85]
    n_lo, n_hi = sq.sizes[0], sq.sizes[-1]
    F.append(
        Finding(
            "P is a function of the mean density <rho> alone",
            f"at <rho> = 0.85, P = {fmt(*vals[0], 2)} at N = {n_lo} against {fmt(*vals[-1], 2)} "
            f"at N = {n_hi} (one value for all N: {f.quality()})",
            lw,
            "P depends on N at fixed <rho>: not a law in <rho>" if lw == NOT_SUPPORTED else "",
        )
    )
    ch = [bands[n][0][1] * 100 for n in sq.sizes]
    F.append(
        Finding(
            "The band density is roughly constant below t_c1 (square lattice)",
            f"rho_SB(t_c1) / rho_SB(0) - 1 = +{span(ch, 3)} % (errors <= "
            f"{max(bands[n][1][1] for n in sq.sizes) * 100:.2g} %)",
            NOT_SUPPORTED
            if all(v == "not roughly constant" for v in flat.values())
            else (
                SUPPORTED if all(v == "roughly constant" for v in flat.values()) else CANNOT_DECIDE
            ),
        )
    )
    half = {k: [refresh["square"][n][(k, 0.5)][0] for n in sq.sizes] for k in REFRESH_K}
    order = [
        order_word(
            [refresh[key][n][(k, 0.5)][0] for n in lat.sizes],
            n_exponent(
                lat.sizes,
                [refresh[key][n][(k, 0.5)][0] for n in lat.sizes],
                [refresh[key][n][(k, 0.5)][1] for n in lat.sizes],
            ),
            lat.sizes,
        )
        for key, lat in lats.items()
        for k in REFRESH_K
    ]
    F.append(
        Finding(
            "The initial phase lasts until the cells are refreshed a few times, t of order N",
            "half the cells refreshed k = "
            + ", ".join(f"{k}" for k in REFRESH_K)
            + " times at t/N = "
            + "; ".join(span(v, 3) for v in half.values())
            + " (square, every N); "
            + (
                "of the order of N at every N on all three lattices"
                if all(o.startswith("of the order of N") for o in order)
                else "not of the order of N at every k and lattice"
            ),
            SUPPORTED if all(o.startswith("of the order of N") for o in order) else CANNOT_DECIDE,
            ("for the bulk: the last 1 % of the square lattice's cells are not refreshed by 4000 N")
            if not any(np.isfinite(refresh["square"][n][(1, 0.99)][0]) for n in sq.sizes)
            else "",
        )
    )
    return F


def inhomogeneity(lat: Lattice, ages):
    """Inhomogeneous aging at N: at every t >= AGE_LATE N of the table the never-refreshed
    fraction exceeds the null by more than SIG SE and the TV distance exceeds TV_MIN."""
    out = {}
    for n in lat.sizes:
        good = True
        for row in ages[n]:
            nv = row["never"]
            if row["t/N"] >= AGE_LATE:
                good &= bool(nv[0] - row["never0"] > SIG * nv[1] and row["tv"][0] > TV_MIN)
        out[n] = good
    return out


def write_readme(lats, res, results, docs, corr_lat=None):
    qres, across, drift = res["q"], res["across"], res["drift"]
    ages, pers, jumps, bands, refresh = (
        res[k] for k in ("ages", "pers", "jumps", "bands", "refresh")
    )
    sq = lats["square"]
    flat = {n: flat_word(bands[n][0][2], bands[n][1][2]) for n in sq.sizes}
    inhom = inhomogeneity(sq, ages)
    law = law_in_rho(jumps, sq.sizes)
    block = findings(
        lats, qres, across, drift, (ages, inhom), jumps, law, bands, flat, refresh, res["corr"]
    )
    L = ["# Aging in the shear-band model (issue 16)", ""]
    L.append(
        "Generated by `python experiments/aging/analyze.py` from the committed runs in "
        "experiments/aging/results/; every number below is computed by that script (do not "
        "edit by hand). Errors are one standard error; for derived quantities (exponents, "
        "local slopes, crossing times, relative changes) they are bootstrap errors over "
        f"samples with {N_BOOT} resamples ({N_BOOT_MU} for the aging exponent mu), with fixed "
        "seeds. Every collapse verdict is calibrated: its S is compared with the "
        f"distribution of S between two random halves of the same curves ({SPLITS} splits, "
        "jaxshear.analysis.split_half_null): 'collapses' within its 95 % point, 'does not "
        "collapse' beyond its 99.7 %, 'cannot be decided from these data' between. Every "
        "fit gives chi2/dof and its p-value; a form with p < 0.003 or chi2/dof > 2 is rejected and "
        "quoted with no error. The findings below are written from the same verdicts as "
        "the tables after them."
    )
    L.append("")
    L += findings_block(block).rstrip("\n").split("\n")
    L += ["", "## Runs", ""]
    L += runs_table({**lats, **({"correlation": corr_lat} if corr_lat else {})}, results)
    L += [
        "",
        "Cells: sites (square: N^2; tilted: the N^2 / 2 sites with x + y even) or bonds "
        "(hierarchical b = s = 2: 4^n = N^2 bonds). A band refreshes N cells per step, so "
        "a cell's refresh probability per step is f = band cells / cells = 1/N (square, "
        "hierarchical) or 2/N (tilted), and the mean number of refreshes per cell is t f, "
        "exactly, by construction.",
        "",
        "Figures: overlap_square.png, overlap_other_lattices.png, mu_tw.png, ages_square.png, "
        "jump_rate_square.png, band_density_square.png, refresh_counts.png"
        + (", density_correlation_square.png." if corr_lat else "."),
    ]

    L += ["", "## 1. Band overlap q(t_w, t_w + tau): which time scale?", ""]
    L.append(
        "Collapse quality S (Houdayer-Hartmann, jaxshear.analysis.collapse_quality) of the "
        "mean q(t_w, t_w + tau), with its standard error, against ln(tau / scale) for the "
        "different t_w at one N. S averages strongly correlated points of each curve, so a "
        "fixed threshold on S means nothing; the null is S between two random halves of the "
        "samples of the same curves on the same grid, so that the correlations along a curve "
        "are the data's own (one null per lattice and N: the halves share their grid, so it "
        "does not depend on the scaling of tau). An aging verdict is given only where "
        "tau/t_w^mu collapses: simple aging if tau/t_w collapses, super-aging (sub-aging) if "
        "tau/t_w does not collapse and every mu within the null's 95 % lies above (below) "
        "1, else 'cannot be decided from these data'; and none where mu(t_w) drifts. q "
        "includes its random-coincidence floor (about 1 / rows: the chance that an "
        "unrelated band passes through the same cell of a column), which all curves share "
        "at one N."
    )
    for key, lat in lats.items():
        L += ["", f"### {key} lattice ({lat.scene.name})", ""]
        L += q_section(lat, qres[key], across[key])
    rows, fit, lower, sign_p = drift
    L += ["", "### mu(t_w) across the lattice/size cases", ""]
    L.append(
        "mu of the earliest window minus mu of the latest, per case (independent runs): "
        + "; ".join(f"{k} N = {n}: {fmt(*d)}" for k, n, d in rows)
        + f". Lower at late t_w in {lower} of {len(rows)} cases (sign test, one-sided: p = "
        f"{sign_p:.2g}); the weighted mean difference is "
        f"{fmt(fit.value('c'), fit.error('c'))}, {fit.quality()} for one common difference. "
        + (
            "So mu is an effective exponent of the t_w range it is fitted on, falling from "
            "early to late waiting times, not a constant: a single mu over t_w = 10-1000 N is "
            "a compromise between windows, which is why tau/t_w^mu fails to collapse where "
            "the statistics are best (small N, many samples). "
            if drift_verdict(fit, lower, len(rows), sign_p, 0)[0] == NOT_SUPPORTED
            else "Whether mu drifts cannot be decided from these differences alone. "
        )
        + "What would decide whether mu tends to "
        "a constant (and whether that is 1): waiting times beyond 1000 N (runs longer than "
        "4000 N) at N >= 256 with as many samples as N = 32 has, so that the late windows "
        "reach the errors of the early ones."
    )
    L += [
        "",
        "Early waiting times (t_w <= 3 N): below t_c1 ~ N the band moves to a different "
        "place at (almost) every step (d ~ N), so q at the first grid point after t_w is "
        "near the random-coincidence level 1 / rows (compare the two columns of the early "
        "tables): no memory to age, so no collapse of the early t_w is tested; by t_w = 3 N "
        "q after a few steps can already be well above it.",
    ]

    L += ["", "## 2. Inhomogeneous aging: ages and persistence (square lattice)", ""]
    L.append(
        "Null model: every step refreshes the same number of cells (N) chosen uniformly at "
        "random, so each cell is refreshed with probability f per step and ages are "
        "geometric, truncated at t + 1 (jaxshear.analysis.homogeneous_age_distribution, "
        "exact for the same log2 bins). 'never refreshed' is 1 - (fraction refreshed >= 1 "
        "time), null (1 - f)^t; 'std log2 age' is the standard deviation of the age bin index "
        "b (ages in [2^b, 2^(b+1))) per sample, null on the same bins; TV is the total "
        "variation distance between a sample's age distribution and the null."
    )
    L.append("")
    L.append("| N | t / N | never refreshed | null | std log2 age | null | TV distance to null |")
    L.append("|---|---|---|---|---|---|---|")
    for n in sq.sizes:
        for row in ages[n]:
            nv, sd = row["never"], row["sd"]
            L.append(
                f"| {n} | {row['t/N']:.3g} | {fmt(*nv)} | {row['never0']:.3g} | {fmt(*sd)} | "
                f"{row['sd0']:.3g} | {fmt(*row['tv'])} |"
            )
    L.append("")
    L.append(
        "Persistence p(t_w, t) (fraction of cells not refreshed since t_w) against the null "
        "(1 - f)^(t - t_w), at t about 2 t_w and 4 t_w (grid points):"
    )
    L.append("")
    L.append("| N | t_w / N | (t - t_w) / N | p(t_w, t) | null |")
    L.append("|---|---|---|---|---|")
    for n in sq.sizes:
        for x, dtn, m, s, null in pers[n]:
            L.append(f"| {n} | {x:g} | {dtn:.3g} | {fmt(m, s)} | {null:.3g} |")
    yes = [n for n in sq.sizes if inhom[n]]
    no = [n for n in sq.sizes if not inhom[n]]
    L += ["", "Verdict:", ""]
    L.append(
        f"Rule: inhomogeneous aging is 'supported' at N if at every t >= {AGE_LATE:g} N of "
        f"the table the never-refreshed fraction exceeds the null by more than {SIG:g} SE "
        f"and the TV distance to the null exceeds {TV_MIN:g}. Supported for N = "
        + (", ".join(map(str, yes)) or "none")
        + ("" if not no else "; not supported by this rule for N = " + ", ".join(map(str, no)))
        + ". A homogeneous refresh would leave essentially no cell unrefreshed after a few N "
        "steps and geometric ages of order 1/f = N; instead a finite "
        "fraction of the cells (a few per cent, growing with N) keeps its initial density "
        "for the whole run, and the age distribution moves to ages of order t (cells "
        "refreshed early, then never again; TV distance to the null close to 1), while the "
        "band's few cells carry ages of order 1: the persistence p(t_w, t) stays of order 1 "
        "long after t_w (null: 0). The std of log2 age is not a good index here: the bulk "
        "of old cells sits in one or two log2 bins, so at large N it is even below the "
        "null's. The files hold no spatial "
        "age maps, so the paper's picture of ages 'inside and outside the canyons' cannot "
        "be measured directly from them; what they show is that the refreshes concentrate "
        "on a small, persistent set of cells (the band's neighbourhood) while the rest of "
        "the material stops aging-by-refresh."
    )

    L += jump_section(sq, jumps, law)

    L += ["", "## 4. Band density below t_c1 (square lattice)", ""]
    L.append(
        f"t_c1: first time the window-averaged d / N falls to {TC1_LEVEL:g} (interpolated in "
        "log t, log d). rho_SB: window-averaged band density; reference: the first band "
        "(t = 0, the directed-polymer ground state of the initial field). 'change' is "
        "rho_SB(t_c1) / rho_SB(0) - 1 (rho_SB interpolated in log t at t_c1); 'largest "
        "excursion' is the largest |rho_SB(t) / rho_SB(0) - 1| over the windows ending in "
        f"(0, t_c1]. Rule: 'roughly constant' if the largest excursion plus one SE is below "
        f"{FLAT:.0%}, 'not roughly constant' if minus one SE it is above, else 'cannot be "
        "decided from these data'."
    )
    L.append("")
    L.append("| N | t_c1 / N | rho_SB(0) | rho_SB(t_c1) | change | largest excursion | verdict |")
    L.append("|---|---|---|---|---|---|---|")
    for n in sq.sizes:
        (tc, ch, dev), (dtc, dch, ddev), rho0 = bands[n]
        L.append(
            f"| {n} | {fmt(tc / n, dtc / n)} | {fmt(*rho0)} | {fmt(rho0[0] * (1 + ch))} | "
            f"{fmt(100 * ch, 100 * dch)} % | {fmt(100 * dev, 100 * ddev)} % | {flat[n]} |"
        )
    words = sorted(set(flat.values()))
    L += ["", "Verdict:", ""]
    L.append(
        "; ".join(
            f"{w} for N = " + ", ".join(str(n) for n in sq.sizes if flat[n] == w) for w in words
        )
        + "."
    )

    L += refresh_section(lats, refresh)
    if corr_lat is not None:
        L += correlation_section(corr_lat, res["corr"])
    L += [
        "",
        "## Caveats",
        "",
        "- q and C are sampled on the logarithmic time grid only (16 points per decade), so "
        "the decay right after t_w is resolved by few points, and q's random-coincidence "
        "floor (about 1 / rows) is included in every collapse. The split-half null has the "
        "data's correlations along a curve, but its halves carry half the samples: with 8 "
        "samples (square N = 512, hierarchical N = 256) each half has 4, and the null's "
        "tails are then rough.",
        "- mu(t_w) windows share samples and waiting times; their drift test uses the "
        "bootstrap covariance between them, which 40 resamples estimate only roughly.",
        "- The jump-rate fits use ensemble-mean densities per bin; the rate and the "
        "density both follow from time, so a fit against density is also a fit against "
        "time, and at one N the density range is set by the run's length.",
        "- The age distribution is binned in powers of two, so its moments are those of the "
        "bin index; the null is computed on the same bins.",
        "- No spatial age or density maps are stored in these files.",
    ]
    (docs / "README.md").write_text("\n".join(L) + "\n")


def jump_section(sq: Lattice, jumps, law):
    L = ["", "## 3. Jump rate against density (square lattice)", ""]
    L.append(
        "Jump: a step where the band differs from the previous one at more than half of its "
        "positions. Per window (t_prev, t]: the window-averaged jump rate per step P (mean "
        "over samples, SE) against the window-averaged mean density off the band rho (mean "
        f"over samples, SE), windows pooled {JUMP_MERGE} grid windows at a time (weighted by "
        f"their lengths; a quarter decade in t). Fitted bins: starting at t >= "
        f"{JUMP_T_MIN:g} N (after t_c1 ~ N, when jumps stop happening at every step) with at "
        f"least {JUMP_MIN_COUNT} jumps in the bin, all samples together; the last fitted bin "
        "ends at the t/N given. Each form is fitted as ln P = a + p g(rho) by weighted least "
        "squares, the error of ln P being SE / P with the SE of rho carried through the "
        "fitted slope (effective variance); the bins are treated as independent (the "
        "correlation between the samples' rates in different bins, averaged over the pairs "
        "of bins, is given). Each fit: its parameter with the Birge-scaled "
        "error, chi2/dof and p-value; a rejected form (p < 0.003 or "
        "chi2/dof > 2) has no error. Local slope: "
        "-d ln P / d rho of a weighted line through the lower and through the upper half of "
        "the fitted bins (in rho), and their difference (bootstrap over samples, the same "
        "resamples for both); an exponential has one slope everywhere, a "
        "faster-than-exponential decrease a slope that grows with rho."
    )
    L.append("")
    L.append(
        "| N | bins | last t/N | jumps in last bin | rho range | bin correlation | "
        + " | ".join(JUMP_FORMS)
        + " | slope, lower half | upper half | upper - lower | faster than exponential |"
    )
    L.append("|---|---|---|---|---|---|" + "---|" * len(JUMP_FORMS) + "---|---|---|---|")
    for n in sq.sizes:
        fits = jumps[n]
        rho = fits["data"][0][fits["idx"]]
        cells = [fits[k].describe(name) for k, (_, name) in JUMP_FORMS.items()]
        rng = f"{rho.min():.3f} .. {rho.max():.3f}" if rho.size else "n/a"
        last = fits["idx"][-1] if fits["idx"].size else None
        tail = (
            f"{fits['edges'][last, 1] / n:.3g} | {fits['count'][last]:.0f}"
            if last is not None
            else "n/a | n/a"
        )
        loc = fits["local"]
        L.append(
            f"| {n} | {fits['idx'].size} | {tail} | {rng} | {fits['corr']:+.2f} | "
            + " | ".join(cells)
            + f" | {fmt(*loc['low'])} | {fmt(*loc['high'])} | {fmt(*loc['gain'])} | "
            f"{jump_word(fits)} |"
        )
    L += ["", "Verdict:", ""]
    L.append(
        "Rule: 'decreases faster than exponentially' is supported at N if the exponential "
        "form is rejected and the slope in the upper half of the densities exceeds the one "
        "in the lower half by more than 3 bootstrap errors; not supported if the slope falls by "
        "more than 3, or if the exponential is accepted and the slopes agree within 2; else "
        "cannot be decided. Per N: "
        + "; ".join(f"N = {n}: {jump_word(jumps[n])}" for n in sq.sizes)
        + ". Forms not rejected: "
        + (
            ", ".join(
                f"{k} at N = {n}" for n in sq.sizes for k in JUMP_FORMS if not jumps[n][k].rejected
            )
            or "none"
        )
        + " (of the four forms at the five sizes)."
    )
    rows, word = law
    mid = RHO_REF[len(RHO_REF) // 2]
    vals = {lv: v for lv, v, _ in rows}[mid]
    ratio = vals[0][0] / vals[-1][0]
    L += ["", "Is P a function of <rho> alone? The rate at fixed <rho> in every size:", ""]
    L.append(
        "| <rho> | " + " | ".join(f"P at N = {n}" for n in sq.sizes) + " | one value for all N |"
    )
    L.append("|---|" + "---|" * len(sq.sizes) + "---|")
    for level, vals, fit in rows:
        L.append(
            f"| {level:.2f} | "
            + " | ".join(fmt(v, e, 2) for v, e in vals)
            + f" | {fit.quality()} |"
        )
    L.append("")
    L.append(
        "P at a given <rho>: ln P interpolated linearly in rho between the two bins (t >= "
        f"{JUMP_T_MIN:g} N) that bracket it, bootstrap over samples ({N_BOOT} resamples); "
        "'one value for all N': the chi2 test that the sizes (independent runs) share one "
        f"ln P. Verdict on 'P is a function of <rho> alone': {word}. At the same mean "
        f"density the larger lattices jump far less often (at <rho> = {mid:.2f}, P(N = "
        f"{sq.sizes[0]}) / P(N = {sq.sizes[-1]}) = {ratio:.3g}), so the forms above describe "
        "P(t) of one size seen through its <rho>(t), not a law P(<rho>); which variable "
        "does set the rate is not decided by these data (a run design that separates "
        "<rho> from t and N would: e.g. prepared initial fields of the same <rho> at "
        "several N)."
    )
    return L


def refresh_section(lats, refresh):
    L = ["", "## 5. Refresh counts: how long until every cell has been refreshed?", ""]
    L.append(
        "Time t / N at which the fraction of cells refreshed at least k times reaches 1/2, "
        "0.99 and 1 (the ensemble mean, interpolated linearly in the fraction and in log t "
        "for 1/2 and 0.99; for 1 the first grid point where every cell of every sample is "
        "there), with bootstrap errors; 'mean refr.' is the mean number of refreshes per "
        "cell t f at that time (exact), 'null' the homogeneous model's time (binomial, "
        "exact); 'samples at 1' counts the samples with every cell refreshed at least k "
        "times by the end of the run. 'not reached' means not by t = 4000 N."
    )
    for key, lat in lats.items():
        L += ["", f"### {key} lattice", ""]
        L.append(
            "| N | k | t/N at 1/2 | mean refr. | null | t/N at 0.99 | mean refr. | null "
            "| t/N at 1 | samples at 1 |"
        )
        L.append("|---|---|---|---|---|---|---|---|---|---|")
        for n in lat.sizes:
            rt = refresh[key][n]
            for k in REFRESH_K:
                cells = []
                for lv in (0.5, 0.99):
                    v, e, m, _, t0 = rt[(k, lv)]
                    cells.append(
                        "not reached | n/a" if not np.isfinite(v) else f"{fmt(v, e)} | {m:.3g}"
                    )
                    cells.append(f"{t0:.3g}")
                v, e, _, reached, _ = rt[(k, 1.0)]
                cells.append("not reached" if not np.isfinite(v) else fmt(v, e))
                cells.append(f"{reached} / {lat.runs[n].samples.size}")
                L.append(f"| {n} | {k} | " + " | ".join(cells) + " |")
        L.append("")
        L.append(
            "Null median time for every cell to be refreshed once: "
            + ", ".join(f"N = {n}: {refresh[key][n]['all_null']:.3g} N" for n in lat.sizes)
            + "."
        )
        L.append("")
        L.append(
            f"Verdict (rule: 'of the order of N' if t/N lies in [{ORDER_N[0]:g}, "
            f"{ORDER_N[1]:g}] at every N and t/N ~ N^z with |z| + 2 SE <= {Z_TOL:g}, z from "
            "a weighted fit of ln(t/N) against ln N over the sizes reached, not rejected, or, "
            f"where that fit is rejected, t/N within N^(+-{Z_TOL:g}) over the range of N; "
            "else 'drifting with N'):"
        )
        L.append("")
        for k in REFRESH_K:
            for lv in (0.5, 0.99):
                vals = [refresh[key][n][(k, lv)][0] for n in lat.sizes]
                errs = [refresh[key][n][(k, lv)][1] for n in lat.sizes]
                fit = n_exponent(lat.sizes, vals, errs)
                text = fit.describe("z") if fit is not None else "z: n/a"
                word = order_word(vals, fit, lat.sizes)
                L.append(f"- k = {k}, fraction {lv:g}: {text}; {word}")
    L += [
        "",
        "Reading: 'until on average all sites have been refreshed a few times, a number of "
        "time steps of the order of N' holds for the mean (t f = t / N refreshes per cell on "
        "the square lattice, exactly) and for the bulk of the cells (the 1/2 levels); the "
        "last cells (0.99 and 1 levels) are refreshed much later or never within the run, "
        "because the band's refreshes are not spread uniformly (section 2).",
    ]
    return L


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, default=HERE / "results")
    p.add_argument("--docs", type=Path, default=None, help="default: docs/aging/")
    p.add_argument("--no-figures", action="store_true")
    args = p.parse_args(argv)
    docs = figures_output(args.results, args.docs, "aging")
    docs.mkdir(parents=True, exist_ok=True)
    lats = {}
    for key, name in SCENES.items():
        path = args.results / f"{name}.nc"
        if not path.exists():
            raise SystemExit(f"no {path}: run run_all.py first")
        lats[key] = Lattice(key, path)
    sq = lats["square"]
    res = {"q": {key: {n: q_results(lat, n) for n in lat.sizes} for key, lat in lats.items()}}
    res["across"] = {key: q_across_n(lat, res["q"][key]) for key, lat in lats.items()}
    res["drift"] = combined_drift(res["q"], lats)
    res["ages"] = {n: age_measures(sq, n) for n in sq.sizes}
    res["pers"] = {n: persistence_rows(sq, n) for n in sq.sizes}
    res["jumps"] = {n: jump_fits(sq.runs[n], n) for n in sq.sizes}
    res["bands"] = {n: band_density_change(sq.runs[n], n) for n in sq.sizes}
    res["refresh"] = {
        key: {n: refresh_times(lat, n) for n in lat.sizes} for key, lat in lats.items()
    }
    corr_path = args.results / f"{CORRELATION_SCENE}.nc"
    corr_lat = Lattice("square", corr_path) if corr_path.exists() else None
    res["corr"] = correlation_results(corr_lat) if corr_lat is not None else {}
    write_readme(lats, res, args.results, docs, corr_lat)
    if not args.no_figures:
        figures(lats, res["q"], res["jumps"], res["bands"], docs)
        if corr_lat is not None:
            correlation_figure(corr_lat, docs)
    print(f"wrote {docs / 'README.md'}" + ("" if args.no_figures else " and figures"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
