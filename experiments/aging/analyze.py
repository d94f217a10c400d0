"""Aging of the shear-band model (issue 16): verdicts and figures from the aging runs.

    python experiments/aging/analyze.py                 # results/ -> docs/aging/README.md + PNGs
    python experiments/aging/analyze.py --no-figures    # README.md only (fast)
    python experiments/aging/analyze.py --results R --docs D

The paper (PRL 84, 3851) speaks of an "inhomogeneous aging of the material", of a jump
probability that "decreases faster than exponentially with increasing density", of a
band density "roughly constant" below t_c1 ~ N, and of an initial phase lasting "until on
average all sites have been refreshed a few times, a number of time steps of the order of
N". This script tests those statements and the scaling of the two-time band overlap
q(t_w, t) on the committed runs of experiments/aging/. Every number in the README is
computed here; every verdict word is chosen by a rule stated in the README. Bootstrap
seeds are fixed, so the README is reproduced byte for byte.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

import jaxshear
from jaxshear.analysis import (
    best_collapse_exponent,
    bootstrap,
    collapse_quality,
    crossing_time,
    fit_log_linear,
    homogeneous_age_distribution,
    homogeneous_refresh_fraction,
    rise_time,
)
from jaxshear.io import from_dataset, scene_of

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
N_BOOT = 200  # resamples for crossing times, fit parameters, band-density changes
N_BOOT_MU = 40  # resamples for the aging exponent mu (each one a minimisation of S)
LATE_TW = 10.0  # late waiting times: t_w >= LATE_TW N
EARLY_TW = 3.0  # early waiting times: t_w <= EARLY_TW N
S_OK = 2.0  # a collapse with S <= S_OK is "within errors"
MU_GRID = np.linspace(0.0, 2.0, 21)
AGE_T = (1.0, 10.0, 100.0, 1000.0, 4000.0)  # t / N at which the age distribution is shown
AGE_LATE = 10.0  # the inhomogeneity rule uses t >= AGE_LATE N
SIG = 3.0  # "exceeds the null" means by more than SIG standard errors
TV_MIN = 0.5  # and the age distribution is far from the null: TV distance above this
JUMP_MERGE = 4  # jump-rate bins: 4 consecutive grid windows (a quarter decade) pooled
JUMP_T_MIN = 1.0  # fitted bins start at t >= JUMP_T_MIN N (after t_c1 ~ N: jumps no
# longer happen at every step) ...
JUMP_MIN_COUNT = 10  # ... and hold at least this many jumps (all samples together)
FLAT = 0.10  # "roughly constant": relative change below 10 %
TC1_LEVEL = 0.9
REFRESH_K = (1, 2, 4)
REFRESH_LEVELS = (0.5, 0.99, 1.0)
ORDER_N = (0.1, 30.0)  # "of the order of N": t / N inside this range ...
Z_TOL = 0.1  # ... and t/N ~ N^z with |z| <= Z_TOL (roughly N-independent t / N)
JUMP_FORMS = {
    "exp(-k rho)": (lambda rho: rho, "k", -1.0),
    "exp(-k rho^2)": (lambda rho: rho**2, "k", -1.0),
    "exp(-k / (1 - rho))": (lambda rho: 1 / (1 - rho), "k", -1.0),
    "(1 - rho)^m": (lambda rho: np.log(1 - rho), "m", 1.0),
}


# ----------------------------------------------------------------------------- helpers
def stats(x):
    """Mean and standard error over axis 0 of the finite entries (NaN where < 2)."""
    x = np.asarray(x, dtype=float)
    ok = np.isfinite(x)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = np.where(ok, x, 0.0).sum(axis=0) / n
        v = np.where(ok, (x - m) ** 2, 0.0).sum(axis=0) / (n - 1)
        return np.where(n > 0, m, np.nan), np.where(n > 1, np.sqrt(v / n), np.nan)


def fmt(v, e=None, digits=3):
    if v is None or not np.isfinite(v):
        return "n/a"
    if e is None or not np.isfinite(e):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g} +- {e:.2g}"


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
        band, cells, _ = self.cells(n)
        return band / cells

    def late(self, n):
        return [i for i, t in enumerate(self.tw[n]) if t >= LATE_TW * n]

    def early(self, n):
        return [i for i, t in enumerate(self.tw[n]) if t <= EARLY_TW * n]


# ----------------------------------------------------------------------------- overlap
def q_curves(r, tw, idx, scale, per=None):
    """(ln(tau / scale(i)), mean q, SEM) for the waiting times idx, tau = t - t_w >= 1."""
    per = r.values["band_overlap"] if per is None else per
    out = []
    for i in idx:
        tau = r.t - tw[i]
        keep = tau >= 1
        m, s = stats(per[:, keep, i])
        out.append((np.log(tau[keep] / scale(i)), m, s))
    return out


def mu_fit(r, tw, idx, per):
    """mu minimising S of the curves against ln(tau / t_w^mu) = ln tau - mu ln t_w: the
    means and errors over samples do not depend on mu, so they are formed once."""
    base = q_curves(r, tw, idx, lambda i: 1.0, per)
    logs = [math.log(tw[i]) for i in idx]

    def curves_of(mu):
        return [(x - mu * lw, m, e) for (x, m, e), lw in zip(base, logs, strict=True)]

    return best_collapse_exponent(curves_of, MU_GRID)


def q_test(lat: Lattice, n):
    r, tw = lat.runs[n], lat.tw[n]
    late = lat.late(n)
    res = {
        "tau": collapse_quality(q_curves(r, tw, late, lambda i: 1.0)),
        "tau/tw": collapse_quality(q_curves(r, tw, late, lambda i: tw[i])),
    }

    def fit_mu(per):
        return mu_fit(r, tw, late, per)

    mu, s_mu = fit_mu(r.values["band_overlap"])
    _, dmu, _ = bootstrap(
        r.values["band_overlap"], lambda x: fit_mu(x)[0], n_boot=N_BOOT_MU, seed=16 + n
    )
    res["mu"] = (mu, dmu, s_mu)
    early = lat.early(n)
    res["early_S"] = {
        "tau": collapse_quality(q_curves(r, tw, early, lambda i: 1.0)),
        "tau/tw": collapse_quality(q_curves(r, tw, early, lambda i: tw[i])),
    }
    q1 = []
    for i in range(tw.size):
        k = int(np.searchsorted(r.t, tw[i], side="right"))
        q1.append((*stats(r.values["band_overlap"][:, k, i]), int(r.t[k] - tw[i])))
    res["q1"] = q1
    return res


def two_time_test(lat: Lattice, n, name, seed):
    """S of the late waiting times' curves of observable ``name`` against tau, tau/t_w
    and tau/t_w^mu (mu fitted, bootstrap error)."""
    r, tw = lat.runs[n], lat.tw[n]
    per = r.values[name]
    late = lat.late(n)
    res = {
        "tau": collapse_quality(q_curves(r, tw, late, lambda i: 1.0, per)),
        "tau/tw": collapse_quality(q_curves(r, tw, late, lambda i: tw[i], per)),
    }

    def fit_mu(x):
        return mu_fit(r, tw, late, x)

    mu, s_mu = fit_mu(per)
    _, dmu, _ = bootstrap(per, lambda x: fit_mu(x)[0], n_boot=N_BOOT_MU, seed=seed)
    res["mu"] = (mu, dmu, s_mu)
    return res


def correlation_section(lat: Lattice):
    """C(t_w, t) beside q(t_w, t) from the same runs: which time scale, and do they age
    alike (their mu compared in combined standard errors)."""
    L = ["", "## 6. Density correlation C(t_w, t) (square lattice)", ""]
    L += ["![C(t_w, t)](density_correlation_square.png)", ""]
    L.append(
        f"From the scene {lat.scene.name}: C(t_w, t) is the connected correlation over the "
        "cells of the density at t_w and at t, normalised by its value at t = t_w (exact "
        "integer moments, docs/model.md), with q(t_w, t) of the same runs. The same tests "
        f"as for q in section 1 (late waiting times t_w >= {LATE_TW:g} N; S rule S <= "
        f"{S_OK:g}; mu from minimising S, bootstrap over samples, {N_BOOT_MU} resamples). "
        "C and q age alike at N if their mu differ by at most 2 combined standard errors."
    )
    L.append("")
    L.append(
        "| N | samples | C: S(tau) | C: S(tau/t_w) | C: mu | C: S(mu) | C: mu verdict | "
        "q: mu (same runs) | mu_C - mu_q in SE | C at the last t, per late t_w |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    words = []
    for n in lat.sizes:
        c = two_time_test(lat, n, "density_correlation", 60 + n)
        q = two_time_test(lat, n, "band_overlap", 80 + n)
        r = lat.runs[n]
        (mc, dc, sc), (mq, dq, _) = c["mu"], q["mu"]
        z = (mc - mq) / math.hypot(dc, dq)
        end = r.values["density_correlation"][:, -1, :]  # the last grid point
        last = ", ".join(
            fmt(
                float(np.mean(end[:, i])),
                float(np.std(end[:, i], ddof=1) / math.sqrt(end.shape[0])),
                2,
            )
            for i in lat.late(n)
        )
        L.append(
            f"| {n} | {r.samples.size} | {c['tau'][0]:.3g} | {c['tau/tw'][0]:.3g} | "
            f"{fmt(mc, dc)} | {sc:.3g} | {mu_word(mc, dc)} | {fmt(mq, dq)} | {z:+.1f} | "
            f"{last} |"
        )
        s = {"tau": c["tau"][0], "tau/t_w": c["tau/tw"][0], "tau/t_w^mu": sc}
        ok = [k for k, v in s.items() if v <= S_OK]
        words.append(
            f"N = {n}: C within errors (S <= {S_OK:g}) against "
            f"{', '.join(ok) if ok else 'none of tau, tau/t_w, tau/t_w^mu'}; "
            f"{mu_word(mc, dc)}; "
            + ("C and q age alike" if abs(z) <= 2 else f"C and q age differently ({z:+.1f} SE)")
        )
    L += ["", "Verdict:", ""] + [f"- {w}" for w in words]
    return L


def q_across_n(lat: Lattice):
    """S across sizes of q against ln(tau/N) at each late t_w/N, and pooled."""
    n0 = lat.sizes[0]
    per_tw = []
    for i in lat.late(n0):
        curves = []
        for n in lat.sizes:
            curves += q_curves(lat.runs[n], lat.tw[n], [i], lambda i, n=n: n)
        per_tw.append((lat.tw[n0][i] / n0, collapse_quality(curves)))
    pooled = {}
    for label, scale in (("tau/N", lambda n, i: n), ("tau/tw", lambda n, i: lat.tw[n][i])):
        curves = []
        for n in lat.sizes:
            curves += q_curves(
                lat.runs[n], lat.tw[n], lat.late(n), lambda i, n=n, scale=scale: scale(n, i)
            )
        pooled[label] = collapse_quality(curves)
    return per_tw, pooled


def mu_word(mu, dmu):
    if not (np.isfinite(mu) and np.isfinite(dmu)):
        return "cannot be decided from these data"
    if abs(mu - 1) <= 2 * dmu:
        return "consistent with simple aging (mu = 1 within 2 SE)"
    return "sub-aging (mu < 1 by > 2 SE)" if mu < 1 else "super-aging (mu > 1 by > 2 SE)"


def s_word(s):
    if not np.isfinite(s):
        return "cannot be decided from these data"
    return "collapse within errors" if s <= S_OK else "no collapse"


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
        never = stats(1 - r.values["refresh_count"][:, k, 0])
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
                "sd": stats(sd),
                "sd0": sd0,
                "tv": stats(tv),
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
            m, s = stats(r.values["persistence"][:, k, i])
            rows.append((tw[i] / n, (t - tw[i]) / n, m, s, (1 - f) ** (t - tw[i])))
    return rows


# ----------------------------------------------------------------------------- jumps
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


def jump_fits(r, n):
    stacked, edges = merged_windows(r)
    p, dp = stats(stacked[:, :, 0])
    rho, drho = stats(stacked[:, :, 1])
    count = p * (edges[:, 1] - edges[:, 0]) * r.samples.size
    with np.errstate(invalid="ignore"):
        use = (edges[:, 0] >= JUMP_T_MIN * n) & (count >= JUMP_MIN_COUNT) & (dp > 0)
    idx = np.flatnonzero(use)
    out = {"idx": idx, "data": (rho, p, dp, drho), "count": count, "edges": edges}

    def fit(x, g):
        pm = stats(x[:, idx, 0])[0]
        rm = stats(x[:, idx, 1])[0]
        return fit_log_linear(g(rm), pm, dp[idx])

    for j, (label, (g, _, _)) in enumerate(JUMP_FORMS.items()):
        a, b, chi2, dof = fit(stacked, g)
        _, db, _ = bootstrap(stacked, lambda x, g=g: fit(x, g)[1], n_boot=N_BOOT, seed=100 + j)
        out[label] = (a, b, db, chi2, dof)

    def curvature(x):
        pm = stats(x[:, idx, 0])[0]
        rm = stats(x[:, idx, 1])[0]
        ok = pm > 0
        if ok.sum() < 4:
            return np.nan
        w = pm[ok] / dp[idx][ok]
        return float(np.polyfit(rm[ok], np.log(pm[ok]), 2, w=w)[0])

    c, dc, _ = bootstrap(stacked, curvature, n_boot=N_BOOT, seed=200 + n)
    out["curv"] = (c, dc)
    return out


def jump_word(fits):
    """Faster than exponential: ln P concave in rho (curvature < 0 by > 2 SE) and the
    exponential fitting worse (larger chi2/dof) than the best faster form."""
    c, dc = fits["curv"]
    chi_exp = fits["exp(-k rho)"][3]
    chi_fast = min(fits[k][3] for k in list(JUMP_FORMS)[1:])
    if not (np.isfinite(c) and np.isfinite(dc)) or len(fits["idx"]) < 4:
        return "cannot be decided from these data"
    if c < -2 * dc and chi_fast < chi_exp:
        return "supported"
    if c > 2 * dc:
        return "not supported (slower than exponential)"
    if abs(c) <= 2 * dc:
        return "not supported (consistent with exponential)"
    return "cannot be decided from these data"


# ----------------------------------------------------------------------------- band density
def band_density_change(r, n):
    """t_c1 (window-averaged d/N first at 0.9) and the relative change of the
    window-averaged rho_SB from t = 0 to t_c1, and its largest excursion on (0, t_c1]."""
    stacked = np.stack([r.window["hamming_distance"] / n, r.window["band_density"]], axis=2)
    t = r.t.astype(float)

    def measures(x):
        d = stats(x[:, :, 0])[0]
        rho = stats(x[:, :, 1])[0]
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
    rho0 = stats(r.window["band_density"][:, 0])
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
                return rise_time(r.t, stats(x)[0], lv, log=log)

            v, e, _ = bootstrap(per, stat, n_boot=N_BOOT, seed=400 + 10 * k + int(100 * lv))
            reached = int(np.sum(per[:, -1] >= lv))
            t0 = rise_time(tt, null_frac, lv, log=False) if lv < 1 else np.nan
            out[(k, lv)] = (v / n, e / n, v * f, reached, t0 / n)
    _, cells, _ = lat.cells(n)
    # null median time for every cell refreshed once: cells (1 - f)^t = ln 2
    out["all_null"] = math.log(cells / math.log(2)) / -math.log(1 - f) / n
    return out


def n_exponent(sizes, vals, errs):
    """z of t/N ~ N^z (weighted least squares of ln t against ln N) and its error."""
    ns, v, e = np.array(sizes, float), np.array(vals, float), np.array(errs, float)
    ok = np.isfinite(v) & np.isfinite(e) & (e > 0) & (v > 0)
    if ok.sum() < 2:
        return np.nan, np.nan
    x, y, s = np.log(ns[ok]), np.log(v[ok]), e[ok] / v[ok]
    w = 1 / s**2
    xm = np.sum(w * x) / np.sum(w)
    sxx = np.sum(w * (x - xm) ** 2)
    z = np.sum(w * (x - xm) * (y - np.sum(w * y) / np.sum(w))) / sxx
    return float(z), float(1 / np.sqrt(sxx))


def order_word(tn, z, dz):
    """t/N values, z (t/N ~ N^z) and its error -> verdict on 'of the order of N'."""
    tn = np.asarray(tn, float)
    if not np.all(np.isfinite(tn)):
        return "not of the order of N (not reached at every N by t = 4000 N)"
    inside = np.all((tn >= ORDER_N[0]) & (tn <= ORDER_N[1]))
    if inside and np.isfinite(z) and abs(z) <= Z_TOL:
        return "of the order of N, roughly N-independent t/N"
    if inside:
        return "t/N of order 1-10 but drifting with N"
    return "not of the order of N"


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
            m, _ = stats(r.values["density_correlation"][:, keep, i])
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
        mu = qres["square"][n]["mu"][0]
        for i in range(tw.size):
            tau = r.t - tw[i]
            keep = tau >= 1
            m, _ = stats(r.values["band_overlap"][:, keep, i])
            style = "-" if tw[i] >= LATE_TW * n else ":"
            c = cmap(i / (tw.size - 1))
            for ax, x in zip(row, (tau / n, tau / tw[i], tau / tw[i] ** mu), strict=True):
                ax.plot(x[keep], m, style, color=c, lw=1, label=f"t_w = {tw[i] / n:g} N")
        for ax, lab in zip(
            row, ("tau / N", "tau / t_w", f"tau / t_w^mu, mu = {mu:.2f}"), strict=True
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
                m, _ = stats(r.values["band_overlap"][:, keep, i])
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
                stats(r.values["age_distribution"][:, k, :])[0],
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
                stats(r.values["persistence"][:, keep, i])[0],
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
            for label, (g, _, _) in JUMP_FORMS.items():
                a, b = fits[label][:2]
                ax.plot(
                    xs, np.exp(a + b * g(xs)), lw=1, label=f"{label}: chi2/dof {fits[label][3]:.2g}"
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
            r.t[keep] / n, stats(r.window["band_density"])[0][keep], lw=1, label=f"N = {n}"
        )
        axes[1].plot(
            r.t[keep] / n,
            stats(r.window["hamming_distance"] / n)[0][keep],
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
                y = stats(r.values["refresh_count"][:, keep, ks.index(k)])[0]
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


# ----------------------------------------------------------------------------- README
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
        f"Late waiting times t_w / N = {late}; early ones t_w / N = {early}. S of q "
        "against ln tau (no aging), ln(tau / t_w) (simple aging) and ln(tau / t_w^mu) "
        f"(mu minimising S; error: bootstrap over samples, {N_BOOT_MU} resamples), over "
        "all tau = t - t_w >= 1:"
    )
    L.append("")
    L.append(
        "| N | samples | S(tau) late | S(tau/t_w) late | mu | S(mu) | mu verdict "
        "| S(tau) early | S(tau/t_w) early | q at the first grid point after each early t_w "
        "| 1 / rows |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in lat.sizes:
        q = qres[n]
        mu, dmu, smu = q["mu"]
        q1 = [q["q1"][i] for i in lat.early(n)]
        q1s = ", ".join(f"{fmt(m, s, 2)} (tau {d})" for m, s, d in q1)
        L.append(
            f"| {n} | {lat.runs[n].samples.size} | {q['tau'][0]:.3g} ({q['tau'][1]} pts) | "
            f"{q['tau/tw'][0]:.3g} ({q['tau/tw'][1]} pts) | {fmt(mu, dmu)} | {smu:.3g} | "
            f"{mu_word(mu, dmu)} | {q['early_S']['tau'][0]:.3g} | "
            f"{q['early_S']['tau/tw'][0]:.3g} | {q1s} | {1 / lat.cells(n)[2]:.3g} |"
        )
    per_tw, pooled = across
    L.append("")
    L.append(
        "Across sizes: S of q against ln(tau / N) over every N at each late t_w / N (at "
        "fixed t_w / N this is the same as tau / t_w), and pooled over every late t_w and N:"
    )
    L.append("")
    for x, (s, m) in per_tw:
        L.append(f"- t_w = {x:g} N: S = {s:.3g} ({m} points): {s_word(s)}")
    for label, (s, m) in pooled.items():
        L.append(f"- pooled, against {label}: S = {s:.3g} ({m} points): {s_word(s)}")
    return L


def q_verdict(lat: Lattice, qres, across):
    words = []
    for n in lat.sizes:
        q = qres[n]
        s = {"tau": q["tau"][0], "tau/t_w": q["tau/tw"][0], "tau/t_w^mu": q["mu"][2]}
        best = min(s, key=lambda k: s[k])
        ok = [k for k, v in s.items() if v <= S_OK]
        words.append(
            f"N = {n}: smallest S for {best} ({s[best]:.3g}); within errors (S <= {S_OK:g}): "
            f"{', '.join(ok) if ok else 'none'}; mu = {fmt(*q['mu'][:2])}, "
            f"{mu_word(*q['mu'][:2])}"
        )
    per_tw, pooled = across
    bad = [x for x, (s, _) in per_tw if not s <= S_OK]
    words.append(
        "dependence on tau / N alone (pooled over t_w and N): "
        f"{s_word(pooled['tau/N'][0])} (S = {pooled['tau/N'][0]:.3g}); at fixed t_w / N "
        "across N: "
        + (
            "collapse within errors at every late t_w / N"
            if not bad
            else "no collapse at t_w / N = " + ", ".join(f"{x:g}" for x in bad)
        )
    )
    return words


def write_readme(
    lats, qres, across, ages, pers, jumps, bands, refresh, results, docs, corr=(), extra=None
):
    sq = lats["square"]
    L = ["# Aging in the shear-band model (issue 16)", ""]
    L.append(
        "Generated by `python experiments/aging/analyze.py` from the committed runs in "
        "experiments/aging/results/; every number below is computed by that script (do not "
        "edit by hand). Errors are one standard error; for derived quantities (fitted "
        "exponents and parameters, crossing times, relative changes) they are bootstrap "
        f"errors over samples with {N_BOOT} resamples ({N_BOOT_MU} for the aging "
        "exponent mu), with fixed seeds."
    )
    L += ["", "## Runs", ""]
    L += runs_table({**lats, **(extra or {})}, results)
    L += [
        "",
        "Cells: sites (square: N^2; tilted: the N^2 / 2 sites with x + y even) or bonds "
        "(hierarchical b = s = 2: 4^n = N^2 bonds). A band refreshes N cells per step, so "
        "a cell's refresh probability per step is f = band cells / cells = 1/N (square, "
        "hierarchical) or 2/N (tilted), and the mean number of refreshes per cell is t f, "
        "exactly, by construction.",
        "",
        "Figures: overlap_square.png, overlap_other_lattices.png, ages_square.png, "
        "jump_rate_square.png, band_density_square.png, refresh_counts.png"
        + (", density_correlation_square.png." if extra else "."),
    ]

    L += ["", "## 1. Band overlap q(t_w, t_w + tau): which time scale?", ""]
    L.append(
        "Collapse quality S (Houdayer-Hartmann, jaxshear.analysis.collapse_quality) of the "
        "mean q(t_w, t_w + tau), with its standard error, against ln(tau / scale) for the "
        f"different t_w at one N. Rule: S <= {S_OK:g} is a collapse within errors, larger S "
        "none. mu verdict: simple aging if |mu - 1| <= 2 SE, sub-aging if mu < 1, "
        "super-aging if mu > 1 by more than 2 SE. q includes its random-coincidence floor "
        "(about 1 / rows: the chance that an unrelated band passes through the same cell of "
        "a column), which all curves share at one N."
    )
    for key, lat in lats.items():
        L += ["", f"### {key} lattice ({lat.scene.name})", ""]
        L += q_section(lat, qres[key], across[key])
        L += ["", "Verdict:", ""]
        L += [f"- {w}" for w in q_verdict(lat, qres[key], across[key])]
    L += [
        "",
        "Early waiting times (t_w <= 3 N): below t_c1 ~ N the band moves to a different "
        "place at (almost) every step (d ~ N), so q at the first grid point after t_w is "
        "near the random-coincidence level 1 / rows (compare the last two columns): no "
        "memory to age, and the S of the early t_w then mostly measures how the floor "
        "values agree; by t_w = 3 N q after a few steps can already be well above it.",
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
    inhom_ok = {}
    for n in sq.sizes:
        good = True
        for row in ages[n]:
            nv, sd = row["never"], row["sd"]
            L.append(
                f"| {n} | {row['t/N']:.3g} | {fmt(*nv)} | {row['never0']:.3g} | {fmt(*sd)} | "
                f"{row['sd0']:.3g} | {fmt(*row['tv'])} |"
            )
            if row["t/N"] >= AGE_LATE:
                good &= bool(nv[0] - row["never0"] > SIG * nv[1] and row["tv"][0] > TV_MIN)
        inhom_ok[n] = good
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
    yes = [n for n in sq.sizes if inhom_ok[n]]
    no = [n for n in sq.sizes if not inhom_ok[n]]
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

    L += ["", "## 3. Jump rate against density (square lattice)", ""]
    L.append(
        "Jump: a step where the band differs from the previous one at more than half of its "
        "positions. Per window (t_prev, t]: the window-averaged jump rate per step P (mean "
        "over samples, SE) against the window-averaged mean density off the band rho (mean "
        f"over samples), windows pooled {JUMP_MERGE} grid windows at a time (weighted by their "
        f"lengths; a quarter decade in t). Fitted bins: starting at t >= {JUMP_T_MIN:g} N "
        f"(after t_c1 ~ N, when jumps stop happening at every step) with at least "
        f"{JUMP_MIN_COUNT} jumps in the bin, all samples together; the last fitted bin "
        "ends at the t/N given. Each form is fitted as ln P = a + b g(rho) by weighted "
        "least squares "
        "(error of ln P: SE / P; the SE of rho is neglected); parameter errors by bootstrap. "
        "Curvature c: coefficient of rho^2 in a weighted quadratic fit of ln P; ln P is "
        "concave (c < 0) for a faster-than-exponential decrease."
    )
    L.append("")
    L.append(
        "| N | bins | last t/N | jumps in last bin | rho range | "
        + " | ".join(f"{k}: param, chi2/dof" for k in JUMP_FORMS)
        + " | curvature c | verdict |"
    )
    L.append("|---|---|---|---|---|" + "---|" * len(JUMP_FORMS) + "---|---|")
    verdicts = {}
    for n in sq.sizes:
        fits = jumps[n]
        rho = fits["data"][0][fits["idx"]]
        cells = []
        for k, (_, name, sign) in JUMP_FORMS.items():
            _, b, db, chi2, dof = fits[k]
            cells.append(f"{name} = {fmt(sign * b, db)}, {fmt(chi2)} ({dof} dof)")
        verdicts[n] = jump_word(fits)
        rng = f"{rho.min():.3f} .. {rho.max():.3f}" if rho.size else "n/a"
        last = fits["idx"][-1] if fits["idx"].size else None
        tail = (
            f"{fits['edges'][last, 1] / n:.3g} | {fits['count'][last]:.0f}"
            if last is not None
            else "n/a | n/a"
        )
        L.append(
            f"| {n} | {fits['idx'].size} | {tail} | {rng} | "
            + " | ".join(cells)
            + f" | {fmt(*fits['curv'])} | {verdicts[n]} |"
        )
    L += ["", "Verdict:", ""]
    L.append(
        "Rule: 'decreases faster than exponentially' is supported at N if c < 0 by more than "
        "2 SE and the best faster-than-exponential form has a smaller chi2/dof than the "
        "exponential; 'not supported' if c is within 2 SE of 0 (consistent with exponential) "
        "or positive by more than 2 SE. Per N: "
        + "; ".join(f"N = {n}: {v}" for n, v in verdicts.items())
        + ". Best form (smallest chi2/dof) per N: "
        + "; ".join(
            f"N = {n}: {min(JUMP_FORMS, key=lambda k, n=n: jumps[n][k][3])} "
            f"(chi2/dof {min(jumps[n][k][3] for k in JUMP_FORMS):.3g})"
            for n in sq.sizes
        )
        + f". A form with chi2/dof above {S_OK:g} does not describe the data within errors "
        "over the fitted range (the SE of rho and the correlations between windows are "
        "neglected)."
    )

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
    flat = {}
    for n in sq.sizes:
        (tc, ch, dev), (dtc, dch, ddev), rho0 = bands[n]
        flat[n] = flat_word(dev, ddev)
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

    L += ["", "## 5. Refresh counts: how long until every cell has been refreshed?", ""]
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
            f"{ORDER_N[1]:g}] at every N and t/N ~ N^z with |z| <= {Z_TOL:g}, z from a "
            "weighted fit of ln(t/N) against ln N; else 'drifting with N'):"
        )
        L.append("")
        for k in REFRESH_K:
            for lv in (0.5, 0.99):
                vals = [refresh[key][n][(k, lv)][0] for n in lat.sizes]
                errs = [refresh[key][n][(k, lv)][1] for n in lat.sizes]
                z, dz = n_exponent(lat.sizes, vals, errs)
                L.append(f"- k = {k}, fraction {lv:g}: z = {fmt(z, dz)}; {order_word(vals, z, dz)}")
    L += [
        "",
        "Reading: 'until on average all sites have been refreshed a few times, a number of "
        "time steps of the order of N' holds for the mean (t f = t / N refreshes per cell on "
        "the square lattice, exactly) and for the bulk of the cells (the 1/2 levels); the "
        "last cells (0.99 and 1 levels) are refreshed much later or never within the run, "
        "because the band's refreshes are not spread uniformly (section 2).",
    ]
    L += list(corr)
    L += [
        "",
        "## Caveats",
        "",
        "- q is sampled on the logarithmic time grid only (16 points per decade), so the "
        "decay right after t_w is resolved by few points, and its random-coincidence floor "
        "(about 1 / rows) is included in every collapse; S over points in time of one "
        "sample set is a mean over correlated terms.",
        "- The jump-rate fits use ensemble-mean densities per window; the rate and the "
        "density both follow from time, so a fit against density is also a fit against "
        "time.",
        "- The age distribution is binned in powers of two, so its moments are those of the "
        "bin index; the null is computed on the same bins.",
        "- No spatial age or density maps are stored in these files.",
    ]
    (docs / "README.md").write_text("\n".join(L) + "\n")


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
    qres = {key: {n: q_test(lat, n) for n in lat.sizes} for key, lat in lats.items()}
    across = {key: q_across_n(lat) for key, lat in lats.items()}
    sq = lats["square"]
    ages = {n: age_measures(sq, n) for n in sq.sizes}
    pers = {n: persistence_rows(sq, n) for n in sq.sizes}
    jumps = {n: jump_fits(sq.runs[n], n) for n in sq.sizes}
    bands = {n: band_density_change(sq.runs[n], n) for n in sq.sizes}
    refresh = {key: {n: refresh_times(lat, n) for n in lat.sizes} for key, lat in lats.items()}
    corr_path = args.results / f"{CORRELATION_SCENE}.nc"
    corr_lat = Lattice("square", corr_path) if corr_path.exists() else None
    corr = correlation_section(corr_lat) if corr_lat is not None else []
    extra = {"correlation": corr_lat} if corr_lat is not None else {}
    write_readme(
        lats, qres, across, ages, pers, jumps, bands, refresh, args.results, docs, corr, extra
    )
    if not args.no_figures:
        figures(lats, qres, jumps, bands, docs)
        if corr_lat is not None:
            correlation_figure(corr_lat, docs)
    print(f"wrote {docs / 'README.md'}" + ("" if args.no_figures else " and figures"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
