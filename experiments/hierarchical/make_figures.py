"""Figures and verdicts for the hierarchical lattice (PRL 84, 3851, last paragraphs).

    python experiments/hierarchical/make_figures.py            # results/ -> docs/hierarchical/
    python experiments/hierarchical/make_figures.py --results R --docs D
    python experiments/hierarchical/make_figures.py --results out/smoke/hierarchical
        # (a smoke run's: into out/smoke/hierarchical/docs/)

The paper's claims on the hierarchical lattice: (1) the slow density increase and the
strong size dependence are seen there too; (2) 1 - <rho> decreases as a sum of power laws
with a vanishing exponent that depends on the number of generations n; (3) the early-time
regime is a single function of t/N; (4) the late-time regime scales as t/N^alpha with
alpha = 1/log(2). Writes hierarchical.png, time_scale.png, README.md and claims.md, both
opening with the same findings block, made from the same verdict structures as the tables.

The statistics (jaxshear.analysis): collapses against their split-half null
(collapse_test); fits with chi^2, dof and p-value, rejected at p < 0.003 or chi2/dof > 2
with no error quoted; points of one run's curve share samples, so the exponent alpha
between successive sizes is tested with its bootstrap covariance and the power-law sums
with a p-value calibrated by a bootstrap of the samples. Every bootstrap resamples
samples, with seed 0.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import jaxshear
from jaxshear.analysis import (
    CANNOT_DECIDE,
    COLLAPSES,
    DOES_NOT_COLLAPSE,
    NOT_SUPPORTED,
    P_REJECT,
    SUPPORTED,
    CollapseTest,
    Finding,
    bootstrap_covariance,
    calibrated_p,
    collapse_quality,
    constancy_test,
    crossing_time,
    findings_block,
    fit_linear,
    fit_power_law,
    fit_saturating,
    fmt,
    local_exponents,
    log_curve,
    mean_sem,
    p_text,
    resampled_means,
    split_half_null,
    test_value,
    verdict_against,
    z_score,
)
from jaxshear.files.io import from_dataset, scene_of
from jaxshear.files.plots import partial_note

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
from scenes import figures_output  # noqa: E402

ALPHAS = {"t/N": 1.0, "t/N^(1/ln 2)": 1 / math.log(2), "t/N^(1/log10 2)": 1 / math.log10(2)}
MIN_GEN = 4  # the collapse and alpha tests leave out the smallest lattices (n < 4)
EARLY = 2.0  # the early regime: scaled time <= EARLY
LATE_SCALED = 20.0  # the late regime of the collapse tests: scaled time >= LATE_SCALED
LATE = 10.0  # the alpha levels and the power-law sums: t >= LATE N
WINDOWS = ((10.0, 100.0), (100.0, 1000.0))  # effective exponents over these t/N; the last
SPLITS = 200  # splits of the split-half null of every collapse test (seed 0)
CALIBRATION = 1000  # bootstrap resamples that calibrate the p-value of a power-law sum
EXPONENT_GRID = np.geomspace(0.002, 2.0, 80)  # the exponents of a two-term power-law sum
REFINE = 41  # a single power law: its exponent refined on this many points around the best
Z_AGREE = 2.0  # two independent values differ if more than this many combined errors apart
Z_DRIFT = 3.0  # an effective exponent drifts if it changes by more than this many errors
PREDICT_AHEAD = 4  # the forms in n are compared this many generations beyond the data


def load(results: Path, name: str):
    path = results / f"{name}.nc"
    if not path.exists():
        return None
    ds = jaxshear.open_result(path)
    scene = scene_of(ds)
    runs = {int(n): from_dataset(ds, scene, int(n)) for n in ds["size"].values}
    return scene, runs, partial_note(ds)  # "" for a finished run


def deficit(r) -> np.ndarray:
    """1 - rho per sample (samples, grid points)."""
    return 1 - r.values["mean_density"]


def curve(r):
    """(t, 1 - <rho>, its standard error), t > 0."""
    keep = r.t > 0
    m, e = mean_sem(deficit(r)[:, keep])
    return r.t[keep], m, e


def pair_list(pairs) -> str:
    """'(2, 3) to (5, 6) and (9, 10)': pairs of successive generations, runs of
    consecutive pairs written as ranges."""
    runs_, out = [], []
    for a, b in pairs:
        if runs_ and runs_[-1][-1][0] == a - 1:
            runs_[-1].append((a, b))
        else:
            runs_.append([(a, b)])
    for r in runs_:
        first, last = r[0], r[-1]
        joint = " and " if len(r) == 2 else " to "
        out.append(
            f"({first[0]}, {first[1]})" + ("" if len(r) == 1 else f"{joint}({last[0]}, {last[1]})")
        )
    return " and ".join(out)


# --- collapses -------------------------------------------------------------------------


def cells(runs, scale, lo=None, hi=None):
    """The per-sample curves of a collapse test: for each size, (ln(t / scale(N)), the
    samples' 1 - rho) at t > 0 with the scaled time in [lo, hi]."""
    out = []
    for n, r in runs.items():
        keep = r.t > 0
        x = r.t[keep] / scale(n)
        k = (x >= (lo or 0)) & (x <= (hi or np.inf))
        out.append((np.log(x[k]), deficit(r)[:, keep][:, k]))
    return out


def collapse(cellset, null=None) -> CollapseTest:
    """S of ln(1 - <rho>) over ``cellset`` against its split-half null (computed here
    unless given: the null depends on the points, not on the scaling of x); curves with
    no overlap give S = nan and no verdict."""
    s, m = collapse_quality([log_curve(x, ps) for x, ps in cellset])
    if m == 0:
        return CollapseTest(float("nan"), 0, np.zeros(0), CANNOT_DECIDE)
    if null is None:
        null = split_half_null(cellset, log_curve, splits=SPLITS, seed=0)
    return CollapseTest(float(s), int(m), null, verdict_against(s, null))


def collapse_table(runs) -> dict:
    """label -> (early, late, whole range): the CollapseTest of each scaling t / N^alpha.
    The whole range holds the same points for every scaling: one null serves all."""
    out, whole_null = {}, None
    for label, alpha in ALPHAS.items():

        def scale(n, alpha=alpha):
            return n**alpha

        whole = cells(runs, scale)
        if whole_null is None:
            whole_null = split_half_null(whole, log_curve, splits=SPLITS, seed=0)
        out[label] = (
            collapse(cells(runs, scale, hi=EARLY)),
            collapse(cells(runs, scale, lo=LATE_SCALED)),
            collapse(whole, whole_null),
        )
    return out


PAIR_TESTS = (
    (f"early (t/N <= {EARLY:g}), t/N", 1.0, None, EARLY),
    (f"late (t/N >= {LATE_SCALED:g}), t/N", 1.0, LATE_SCALED, None),
    (f"late (t/N^(1/ln 2) >= {LATE_SCALED:g}), t/N^(1/ln 2)", 1 / math.log(2), LATE_SCALED, None),
)


def pair_collapses(runs, s) -> list:
    """[(n, n + 1, [CollapseTest of each of PAIR_TESTS])] for successive sizes: how the
    collapse between neighbours changes with n (finite-size corrections)."""
    out = []
    for n1, n2 in itertools.pairwise(runs):
        two = {n1: runs[n1], n2: runs[n2]}
        tests = [
            collapse(cells(two, lambda n, a=alpha: n**a, lo, hi))
            for _l, alpha, lo, hi in PAIR_TESTS
        ]
        out.append((gen(n1, s), gen(n2, s), tests))
    return out


def gen(n: int, s: int) -> int:
    return round(math.log(n, s))


# --- effective exponents and forms in n ------------------------------------------------


def effective_exponents(r, n, n_boot):
    """The effective exponent e = -d ln(1 - <rho>) / d ln t over each of WINDOWS (least
    squares over the grid points with lo <= t/N <= hi) and their bootstrap covariance
    over samples (the windows share samples). Returns (values, covariance); nan for a
    window the run does not reach."""
    masks = [(r.t >= lo * n) & (r.t <= hi * n) for lo, hi in WINDOWS]
    ok = [i for i, k in enumerate(masks) if k.sum() >= 2]
    values = np.full(len(WINDOWS), np.nan)
    cov = np.full((len(WINDOWS), len(WINDOWS)), np.nan)
    if not ok:
        return values, cov

    def stat(per):
        y = mean_sem(per)[0]
        return np.array([-np.polyfit(np.log(r.t[masks[i]]), np.log(y[masks[i]]), 1)[0] for i in ok])

    v, c, _ = bootstrap_covariance(deficit(r), stat, n_boot=n_boot, seed=0)
    values[ok] = v
    cov[np.ix_(ok, ok)] = c
    return values, cov


@dataclass(frozen=True)
class Form:
    """A form of e(n): its label, the fit (a jaxshear.analysis Fit), its limit as
    n -> infinity ((value, error), (0, 0) for a form that vanishes, None for none) and
    its prediction ``ahead`` generations beyond the data."""

    label: str
    fit: object
    limit: tuple | None
    ahead: float


def n_forms(gens, values, errors, n_ahead) -> list[Form]:
    """The candidate forms of the effective exponent against n (different n are
    independent runs: per-point errors), each fitted with jaxshear.analysis.fits."""
    g, e, de = (np.asarray(a, dtype=float) for a in (gens, values, errors))
    one = np.ones_like(g)
    fits = [("constant e = c", constancy_test(e, de))]
    if g.size >= 3:
        fits += [
            (
                "straight line e = c + d n",
                fit_linear(np.column_stack([one, g]), e, de, ("c", "d"), form="e = c + d n"),
            ),
            ("power law e = a n^z", fit_power_law(g, e, de)),
            (
                "exponential e = a exp(-k n)",
                fit_linear(
                    np.column_stack([one, -g]), np.log(e), de / e, ("ln_a", "k"), "e = a exp(-k n)"
                ),
            ),
        ]
    if g.size >= 4:
        fits.append(("saturating e = a - b n^-x", fit_saturating(g, e, de)))
    return [Form(label, f, limit_of(label, f), evaluate(label, f, n_ahead)) for label, f in fits]


def evaluate(label: str, f, n: float) -> float:
    """The value at n of the form ``label`` of e(n) with the fitted parameters of ``f``."""
    if label.startswith("constant"):
        return f.value("c")
    if label.startswith("straight"):
        return f.value("c") + f.value("d") * n
    if label.startswith("power"):
        return math.exp(f.value("ln_a")) * n ** f.value("z")
    if label.startswith("exponential"):
        return math.exp(f.value("ln_a") - f.value("k") * n)
    return f.value("a") - f.value("b") * n ** -f.value("x")


def limit_of(label: str, f):
    """The limit of a fitted form as n -> infinity: (value, error); (0, 0) for a form
    that vanishes; None for one with no finite limit (a straight line, a growing law)."""
    if label.startswith("constant"):
        return (f.value("c"), f.error("c"))
    if label.startswith("power"):
        return (0.0, 0.0) if f.value("z") < 0 else None
    if label.startswith("exponential"):
        return (0.0, 0.0) if f.value("k") > 0 else None
    if label.startswith("saturating"):
        return (f.value("a"), f.error("a")) if f.value("x") > 0 else None
    return None


def vanishing_verdict(forms) -> str:
    """Does e vanish as n -> infinity? Supported when a form that vanishes is accepted and
    every form with a free limit (constant, saturating) is rejected; not supported when
    no vanishing form is accepted and an accepted one tends to a limit more than Z_DRIFT
    errors above 0; cannot be decided otherwise."""
    accepted = [f for f in forms if not f.fit.rejected]
    vanish = [f for f in accepted if f.limit == (0.0, 0.0)]
    free = [f for f in accepted if f.limit not in (None, (0.0, 0.0))]
    if vanish and not free:
        return SUPPORTED
    if not vanish and any(
        np.isfinite(f.limit[1]) and f.limit[0] > Z_DRIFT * f.limit[1] for f in free
    ):
        return NOT_SUPPORTED
    return CANNOT_DECIDE


def parameters(fit) -> str:
    """The parameters with their Birge-scaled errors; none for a rejected form."""
    if fit.rejected:
        return "no parameters quoted"
    names = {"ln_a": "ln a"}
    return ", ".join(f"{names.get(k, k)} = {fmt(fit.value(k), fit.error(k))}" for k in fit.names)


# --- power-law sums ----------------------------------------------------------------------


def power_law_sums(t, targets, dy, terms, chunk: int = 64):
    """The least-squares fit of y(t) = sum_i a_i t^-e_i (``terms`` = 1 or 2) to each row of
    ``targets`` with the per-point errors ``dy`` as weights, exponents on EXPONENT_GRID
    (one term: then refined on REFINE points between the grid neighbours of the best),
    amplitudes >= 0: the search of
    jaxshear.analysis.fit_power_laws, vectorised over many curves at once (``chunk`` rows
    at a time). Returns (exponents (rows, terms), ascending, amplitudes (rows, terms),
    chi^2 (rows,))."""
    grid = EXPONENT_GRID
    cols = np.exp(-grid[:, None] * np.log(t)[None, :]) / dy[None, :]
    b = np.atleast_2d(targets) / dy[None, :]
    gram = cols @ cols.T
    proj = b @ cols.T  # (rows, grid)
    bb = np.sum(b * b, axis=1)
    rows = np.arange(b.shape[0])
    if terms == 1:
        amp = np.maximum(proj / np.diag(gram)[None, :], 0.0)
        chi2 = bb[:, None] - 2 * amp * proj + amp**2 * np.diag(gram)[None, :]
        k = np.argmin(chi2, axis=1)
        lo = grid[np.maximum(k - 1, 0)]
        hi = grid[np.minimum(k + 1, grid.size - 1)]
        fine = np.exp(np.linspace(np.log(lo), np.log(hi), REFINE).T)  # (rows, REFINE)
        c = np.exp(-fine[:, :, None] * np.log(t)[None, None, :]) / dy[None, None, :]
        g = np.sum(c * c, axis=2)
        p = np.einsum("rkp,rp->rk", c, b)
        amp = np.maximum(p / g, 0.0)
        chi2 = bb[:, None] - 2 * amp * p + amp**2 * g
        k = np.argmin(chi2, axis=1)
        return fine[rows, k][:, None], amp[rows, k][:, None], chi2[rows, k]
    i, j = np.triu_indices(grid.size, 1)
    gii, gjj, gij = gram[i, i], gram[j, j], gram[i, j]
    det = gii * gjj - gij**2
    best = np.empty(b.shape[0], dtype=int)
    for start in range(0, b.shape[0], chunk):
        pi, pj = proj[start : start + chunk, i], proj[start : start + chunk, j]
        ni = gjj * pi - gij * pj  # det * a_i
        nj = gii * pj - gij * pi  # det * a_j
        # chi^2 = bb - (a_i p_i + a_j p_j): the best pair has the largest reduction
        gain = np.where((ni < 0) | (nj < 0), -np.inf, (ni * pi + nj * pj) / det)
        best[start : start + chunk] = np.argmax(gain, axis=1)
    pi, pj = proj[rows, i[best]], proj[rows, j[best]]
    d = det[best]
    ai = (gjj[best] * pi - gij[best] * pj) / d
    aj = (gii[best] * pj - gij[best] * pi) / d
    exps = np.column_stack([grid[i[best]], grid[j[best]]])
    return exps, np.column_stack([ai, aj]), bb - (ai * pi + aj * pj)


@dataclass(frozen=True)
class SumFit:
    """A power-law sum fitted over t >= LATE N: exponents (ascending) with bootstrap
    errors, chi^2 with per-point errors, dof, and the p-value calibrated by the bootstrap
    (the fraction of curves made of the fitted form plus resampled fluctuations of the
    mean whose chi^2 is at least the data's): the points share samples, so chi^2 is not
    chi^2-distributed with per-point errors."""

    terms: int
    exponents: np.ndarray
    errors: np.ndarray
    chi2: float
    dof: int
    exceed: int  # calibration curves with a chi^2 at least the data's
    calibration: int  # calibration curves

    @property
    def p(self) -> float:
        return (1 + self.exceed) / (1 + self.calibration)

    @property
    def rejected(self) -> bool:
        return bool(self.p < P_REJECT)

    def p_text(self) -> str:
        """'p = 0.34', or 'p < 0.001' when no calibration curve reaches the data's chi^2."""
        return f"p < {self.p:.1g}" if self.exceed == 0 else f"p = {self.p:.2g}"

    def quality(self) -> str:
        dof = f"chi2/dof = {self.chi2 / self.dof:.2g}" if self.dof > 0 else "no dof"
        return f"{dof}, calibrated {self.p_text()}" + (": rejected" if self.rejected else "")


def sum_fits(r, n, calibration) -> list[SumFit]:
    """One and two power laws fitted to 1 - <rho> at t >= LATE N, each with its calibrated
    p-value and the bootstrap errors of its exponents (``calibration`` resamples of the
    samples, seed 0, shared by both forms)."""
    keep = r.t >= LATE * n
    t, ps = r.t[keep].astype(float), deficit(r)[:, keep]
    m, dy = mean_sem(ps)
    ok = np.isfinite(m) & np.isfinite(dy) & (dy > 0)
    t, ps, m, dy = t[ok], ps[:, ok], m[ok], dy[ok]
    reps = resampled_means(ps, calibration, seed=0)
    out = []
    for terms in (1, 2):
        exps, amps, chi2 = power_law_sums(t, m, dy, terms)
        fitted = np.sum(amps[0][:, None] * t[None, :] ** -exps[0][:, None], axis=0)
        boot, _, _ = power_law_sums(t, reps, dy, terms)
        _, exceed, count = calibrated_p(
            chi2[0], lambda c, terms=terms: power_law_sums(t, c, dy, terms)[2], fitted, m, reps
        )
        out.append(
            SumFit(
                terms,
                exps[0],
                np.std(boot, axis=0, ddof=1),
                float(chi2[0]),
                t.size - 2 * terms,
                exceed,
                count,
            )
        )
    return out


# --- alpha from successive sizes ---------------------------------------------------------


def pair_levels(runs, s, levels_per_pair=3) -> list:
    """[(n1, n2, y)]: for successive sizes (n >= MIN_GEN), levels y of 1 - <rho> that both
    reach at t >= LATE N (their own N) and before the end of the run (log-spaced)."""
    big = {n: r for n, r in runs.items() if gen(n, s) >= MIN_GEN}
    out = []
    for n1, n2 in itertools.pairwise(sorted(big)):
        r1, r2 = big[n1], big[n2]

        def at(r, n):
            t, y, _ = curve(r)
            return float(np.interp(np.log(LATE * n), np.log(t), y))

        hi = min(at(r1, n1), at(r2, n2))
        lo = max(curve(r1)[1][-1], curve(r2)[1][-1])
        if lo < hi:
            out += [(n1, n2, float(y)) for y in np.geomspace(hi, lo, levels_per_pair + 2)[1:-1]]
    return out


@dataclass(frozen=True)
class AlphaAnalysis:
    """alpha = ln(t_(n+1)(y) / t_n(y)) / ln s at the levels ``specs`` ((n1, n2, y)), the
    crossing times t_n(y)/N of the smaller size, the bootstrap covariance of all alphas
    (every size resampled on its own, seed 0: the levels of a pair, and pairs sharing a
    size, are correlated), and the tests: one alpha (``one``), fixed values (label ->
    (value, chi2, dof, p)), and per pair the drift with the level (constancy test and the
    change from the first level to the last in errors)."""

    specs: list
    values: np.ndarray
    cov: np.ndarray
    t_over_n: np.ndarray
    one: object
    fixed: dict
    pairs: list  # [(n1, n2, Fit of constancy, rise, its error)]


def alpha_analysis(runs, s, n_boot) -> AlphaAnalysis | None:
    specs = pair_levels(runs, s)
    if len(specs) < 2:
        return None
    sizes = sorted({n for n1, n2, _ in specs for n in (n1, n2)})
    data = {n: deficit(runs[n]) for n in sizes}

    def alphas(means):
        out = []
        for n1, n2, y in specs:
            t1 = crossing_time(runs[n1].t, means[n1], y)
            t2 = crossing_time(runs[n2].t, means[n2], y)
            out.append(math.log(t2 / t1) / math.log(n2 / n1))
        return np.array(out)

    means = {n: mean_sem(v)[0] for n, v in data.items()}
    values = alphas(means)
    t1 = np.array([crossing_time(runs[n1].t, means[n1], y) / n1 for n1, _n2, y in specs])
    rng = np.random.default_rng(0)
    reps = []
    for _ in range(n_boot):
        resampled = {}
        for n, v in data.items():
            resampled[n] = mean_sem(v[rng.integers(0, v.shape[0], v.shape[0])])[0]
        reps.append(alphas(resampled))
    reps = np.array(reps)
    reps = reps[np.all(np.isfinite(reps), axis=1)]
    cov = np.atleast_2d(np.cov(reps, rowvar=False, ddof=1))
    one = constancy_test(values, cov)
    fixed = {
        label: (v, *(lambda f: (f.chi2, f.dof, f.p_value))(test_value(values, v, cov)))
        for label, v in (("1/ln 2", 1 / math.log(2)), ("1/log10 2", 1 / math.log10(2)))
    }
    pairs = []
    for (n1, n2), group in itertools.groupby(range(len(specs)), key=lambda i: specs[i][:2]):
        idx = list(group)
        if len(idx) < 2:
            continue
        sub = cov[np.ix_(idx, idx)]
        f, last = idx[0], idx[-1]
        rise = values[last] - values[f]
        err = math.sqrt(max(cov[f, f] + cov[last, last] - 2 * cov[f, last], 0.0))
        pairs.append((n1, n2, constancy_test(values[idx], sub), rise, err))
    return AlphaAnalysis(specs, values, cov, t1, one, fixed, pairs)


# --- the analysis, once ------------------------------------------------------------------


@dataclass
class Analysis:
    scene: object
    runs: dict
    geoms: dict
    gens: dict  # n -> generation
    ends: dict  # n -> (1 - <rho> at the end, error)
    exponents: dict  # n -> (values over WINDOWS, covariance)
    forms: dict  # "all" / "big" -> (generations used, [Form])
    n_ahead: int
    sums: dict  # n -> [SumFit (one term), SumFit (two terms)]
    collapses: dict  # label -> (early, late, whole) CollapseTest, n >= MIN_GEN
    pairs: list  # pair_collapses
    alpha: AlphaAnalysis | None
    scales: dict  # time-scale label -> CollapseTest


def analyse(scene, runs, geoms, n_boot) -> Analysis:
    s = scene.segments
    gens = {n: gen(n, s) for n in runs}
    ns = [n for n in runs if gens[n] >= 2]
    ends = {n: mean_sem(deficit(runs[n])[:, -1]) for n in ns}
    exps = {n: effective_exponents(runs[n], n, n_boot) for n in ns}
    n_ahead = max(gens.values()) + PREDICT_AHEAD
    forms = {}
    for key, lo in (("all", 2), ("big", MIN_GEN)):
        use = [n for n in ns if gens[n] >= lo and np.isfinite(exps[n][0][-1])]
        if len(use) >= 2:
            g = [gens[n] for n in use]
            v = [exps[n][0][-1] for n in use]
            e = [math.sqrt(exps[n][1][-1, -1]) for n in use]
            forms[key] = (g, n_forms(g, v, e, n_ahead))
    sums = {n: sum_fits(runs[n], n, CALIBRATION) for n in ns}
    big = {n: r for n, r in runs.items() if gens[n] >= MIN_GEN}
    scales = {}
    for label, x_of in TIME_SCALES:
        cellset = []
        for sc, rs, _ in geoms.values():
            for n, r in rs.items():
                cellset += cells({n: r}, lambda n, sc=sc, x_of=x_of: x_of(sc, n), hi=EARLY)
        scales[label] = collapse(cellset)
    return Analysis(
        scene,
        runs,
        geoms,
        gens,
        ends,
        exps,
        forms,
        n_ahead,
        sums,
        collapse_table(big),
        pair_collapses(runs, s),
        alpha_analysis(runs, s, n_boot),
        scales,
    )


TIME_SCALES = [
    ("s^n = N (band length)", lambda sc, n: n),
    ("b^n (cells / band length)", lambda sc, n: sc.branches ** round(math.log(n, sc.segments))),
    (
        "(b s)^n (cells)",
        lambda sc, n: (sc.branches * sc.segments) ** round(math.log(n, sc.segments)),
    ),
]
SHORT_SCALE = {"s^n = N (band length)": "s^n", "b^n (cells / band length)": "b^n"}
SHORT_SCALE["(b s)^n (cells)"] = "(b s)^n"

COLLAPSE_WORD = {
    COLLAPSES: SUPPORTED,
    DOES_NOT_COLLAPSE: NOT_SUPPORTED,
    CANNOT_DECIDE: CANNOT_DECIDE,
}


def null_text(ct: CollapseTest) -> str:
    if not ct.points:
        return "no overlap of the curves"
    return (
        f"S = {ct.s:.3g} over {ct.points} points against the split-half null's 95 % point "
        f"{ct.q95:.3g} (99.7 %: {ct.q997:.3g})"
    )


def pairs_with(pairs, which: int, verdict: str) -> list[tuple]:
    """The pairs (n, n + 1) whose collapse test number ``which`` has ``verdict``."""
    return [(a, b) for a, b, tests in pairs if tests[which].verdict == verdict]


# --- findings: the verdict structures both documents are written from --------------------


def findings(an: Analysis) -> dict:
    """key -> (short label for the claims table, Finding)."""
    out = {}
    ns = list(an.ends)
    g = an.gens
    tN = f"{an.scene.t_over_N:g}"
    # (1) slow increase, size dependence
    zs = [z_score(an.ends[b], an.ends[a]) for a, b in itertools.pairwise(ns)]
    up = sum(z > Z_AGREE for z in zs)
    down = sum(z < -Z_AGREE for z in zs)
    if len(ns) >= 2:
        total = z_score(an.ends[ns[-1]], an.ends[ns[0]])
        verdict = (
            SUPPORTED
            if total > Z_DRIFT and not down
            else NOT_SUPPORTED
            if total < -Z_AGREE or down
            else CANNOT_DECIDE
        )
        measured = (
            f"{fmt(*an.ends[ns[0]], 4)} at n = {g[ns[0]]} to {fmt(*an.ends[ns[-1]], 4)} at n = "
            f"{g[ns[-1]]}, up by more than {Z_AGREE:g} combined errors at {up} of {len(zs)} "
            "steps n - 1 -> n"
        )
    else:
        verdict, measured = CANNOT_DECIDE, "one size only"
    out["growth"] = (
        "grows with n",
        Finding(
            f"1 - <rho> at t = {tN} N grows with the number of generations n (the paper's slow "
            "density increase and strong size dependence)",
            measured,
            verdict,
        ),
    )
    # (2) the effective exponent against n
    lo, hi = WINDOWS[-1]
    e_label = (
        "The effective exponent e (the slope of -ln(1 - <rho>) against ln t over "
        f"{lo:g} <= t/N <= {hi:g})"
    )
    if "all" in an.forms:
        gs, forms = an.forms["all"]
        by = {f.label.split(" e =")[0]: f for f in forms}
        const = by["constant"].fit
        use = [n for n in ns if g[n] in gs]
        e0, e1 = (an.exponents[n] for n in (use[0], use[-1]))
        span = (
            f"e = {fmt(e0[0][-1], math.sqrt(e0[1][-1, -1]))} at n = {gs[0]} to "
            f"{fmt(e1[0][-1], math.sqrt(e1[1][-1, -1]))} at n = {gs[-1]}"
        )
        out["depends"] = (
            "depends on n",
            Finding(
                f"{e_label} depends on n",
                f"{span}; one constant for all n: {const.quality()}",
                SUPPORTED if const.rejected else NOT_SUPPORTED,
            ),
        )
        if "straight line" in by:
            line = by["straight line"].fit
            out["line"] = (
                "a straight line in n",
                Finding(
                    "e is a straight line in n",
                    line.quality()
                    + (", so no slope is quoted" if line.rejected else f" ({parameters(line)})"),
                    NOT_SUPPORTED if line.rejected else SUPPORTED,
                ),
            )
        accepted = [f for f in forms if not f.fit.rejected and f.label != "constant e = c"]
        rejected = [f for f in forms if f.fit.rejected and f.label != "constant e = c"]

        def short(f):
            return f"{f.label.split(' = ', 1)[1]} ({p_text(f.fit.p_value)}, {limit_text(f)})"

        measured = "not rejected: " + (", ".join(short(f) for f in accepted) or "none")
        if rejected:
            measured += "; rejected (p < 0.003 or chi2/dof > 2): " + ", ".join(
                f.label.split(" = ", 1)[1] for f in rejected
            )
        verdict = vanishing_verdict(forms)
        detail = ""
        # the forms a longer run must tell apart: those not rejected, and where none of
        # them vanishes, the vanishing form that came closest (least chi2/dof)
        rivals = list(accepted)
        if not any(f.limit == (0.0, 0.0) for f in accepted):
            closest = sorted(
                (f for f in rejected if f.limit == (0.0, 0.0) and np.isfinite(f.ahead)),
                key=lambda f: f.fit.chi2_dof,
            )
            rivals += closest[:1]
        if verdict == CANNOT_DECIDE and len(rivals) >= 2:
            pred = [f.ahead for f in rivals]
            need, error, scatter = decisive_samples(an, use, max(pred) - min(pred))
            which = (
                "the forms not rejected"
                if len(accepted) == len(rivals)
                else " and ".join(
                    f.label.split(" = ", 1)[1] + (" (rejected)" if f.fit.rejected else "")
                    for f in rivals
                )
            )
            detail = (
                f"{which} predict e({an.n_ahead}) = {min(pred):.3f} to "
                f"{max(pred):.3f}; a run at n = {an.n_ahead}, N = "
                f"{an.scene.segments**an.n_ahead}, measuring e to +- {error:.2g}, about {need} "
                f"samples at the scatter of n = {scatter}, would tell them apart"
            )
        out["vanish"] = (
            "vanishes as n -> infinity",
            Finding("e vanishes as n -> infinity", measured, verdict, detail),
        )
    else:
        out["depends"] = (
            "depends on n",
            Finding(
                f"{e_label} depends on n",
                f"fewer than two sizes reach t = {hi:g} N",
                CANNOT_DECIDE,
            ),
        )
    # the power-law sums
    two = {n: an.sums[n][1] for n in ns}
    one_rej = sum(an.sums[n][0].rejected for n in ns)
    two_rej = [g[n] for n in ns if two[n].rejected]
    e1 = np.array([two[n].exponents[0] for n in ns])
    de1 = np.array([two[n].errors[0] for n in ns])
    resolved = bool(np.all(e1 > Z_DRIFT * de1))
    drifts = [
        (g[n], v[0] - v[1], math.sqrt(max(c[0, 0] + c[1, 1] - 2 * c[0, 1], 0.0)))
        for n, (v, c) in an.exponents.items()
        if np.all(np.isfinite(v))
    ]
    falling = [x for x in drifts if x[1] > Z_DRIFT * x[2]]
    ps = [two[n].p for n in ns]
    measured = (
        f"two terms are rejected at {len(two_rej)} of {len(ns)} n (calibrated p = "
        f"{min(ps):.2g} to {max(ps):.2g}; one power law: rejected at {one_rej} of {len(ns)}), "
        f"but e1 = {e1.min():.2g} to {e1.max():.2g} with bootstrap errors {de1.min():.2g} to "
        f"{de1.max():.2g}" + ("" if np.all(np.diff(e1) <= 0) else ", not ordered in n")
    )
    if falling:
        (lo0, hi0), (lo1, hi1) = WINDOWS
        measured += (
            f", and e falls with time at fixed n, from {lo0:g}-{hi0:g} N to {lo1:g}-{hi1:g} N, "
            f"by more than {Z_DRIFT:g} errors at {len(falling)} of {len(drifts)} n"
        )
    verdict = NOT_SUPPORTED if two_rej else SUPPORTED if resolved else CANNOT_DECIDE
    detail = ""
    if verdict == CANNOT_DECIDE:
        detail = "the fit does not resolve its exponents; runs to t = " + (
            f"{10 * an.scene.t_over_N:g} N would show where the falling exponent goes"
            if falling
            else f"{10 * an.scene.t_over_N:g} N would"
        )
    out["sum"] = (
        "a sum of power laws",
        Finding(
            f"1 - <rho> at t >= {LATE:g} N is a sum of power laws a1 t^-e1 + a2 t^-e2 with a "
            "slow exponent e1 that depends on n",
            measured,
            verdict,
            detail,
        ),
    )
    # (3) early regime
    early = an.collapses["t/N"][0]
    collapsing = pairs_with(an.pairs, 0, COLLAPSES)
    detail = ""
    if an.pairs:
        first, last = an.pairs[0], an.pairs[-1]
        detail = (
            f"successive sizes: S = {first[2][0].s:.3g} at ({first[0]}, {first[1]}) to "
            f"{last[2][0].s:.3g} at ({last[0]}, {last[1]})"
        )
        if collapsing:
            wide = [t[0].q95 for a, b, t in an.pairs if (a, b) in collapsing]
            detail += f"; the pairs {pair_list(collapsing)} collapse, against null 95 % points " + (
                ", ".join(f"{q:.3g}" for q in wide)
            )
            if last[2][0].verdict == COLLAPSES and first[2][0].verdict == DOES_NOT_COLLAPSE:
                detail += ": corrections to scaling that shrink with n"
                if min(wide) > first[2][0].q95:
                    detail += ", seen through nulls widened by the fewer samples of large n"
    out["early"] = (
        "one function of t/N",
        Finding(
            f"The early regime (t/N <= {EARLY:g}, n >= {MIN_GEN}) is one function of t/N",
            null_text(early),
            COLLAPSE_WORD[early.verdict],
            detail,
        ),
    )
    # (4) late regime
    late = an.collapses["t/N^(1/ln 2)"][1]
    late_n = an.collapses["t/N"][1]
    parts = []
    for word, v in (
        ("collapse", COLLAPSES),
        ("cannot be decided", CANNOT_DECIDE),
        ("do not collapse", DOES_NOT_COLLAPSE),
    ):
        hits = pairs_with(an.pairs, 2, v)
        if hits:
            parts.append(f"{word} at {pair_list(hits)}")
    out["late"] = (
        "one function of t/N^(1/ln 2)",
        Finding(
            f"The late regime (scaled time >= {LATE_SCALED:g}, n >= {MIN_GEN}) is one function "
            "of t/N^(1/ln 2)",
            f"{null_text(late)}; against t/N: S = {late_n.s:.3g}",
            COLLAPSE_WORD[late.verdict],
            ("successive sizes (n, n + 1) against t/N^(1/ln 2): " + "; ".join(parts))
            if parts
            else "",
        ),
    )
    a = an.alpha
    if a is not None:
        lo_i, hi_i = int(np.argmin(a.values)), int(np.argmax(a.values))
        err = np.sqrt(np.diag(a.cov))
        c_ln2 = a.fixed["1/ln 2"]
        rising = sum(r > 0 for *_x, r, _e in a.pairs)
        sig = sum(r > Z_DRIFT * e for *_x, r, e in a.pairs)
        out["alpha"] = (
            "one alpha",
            Finding(
                f"One exponent alpha relates the late times of successive sizes (t_(n+1)(y) / "
                f"t_n(y) = {an.scene.segments}^alpha at levels y reached at t >= {LATE:g} N)",
                f"alpha = {fmt(a.values[lo_i], err[lo_i])} to {fmt(a.values[hi_i], err[hi_i])} "
                f"at {a.values.size} levels; one constant: {a.one.quality()}; alpha = 1/ln 2: "
                f"chi2/dof = {c_ln2[1] / c_ln2[2]:.3g} ({p_text(c_ln2[3])})",
                NOT_SUPPORTED if a.one.rejected else SUPPORTED,
                f"alpha rises with the level, i.e. with time, in {rising} of {len(a.pairs)} pairs, "
                f"by more than {Z_DRIFT:g} errors in {sig}: an effective exponent that drifts, "
                f"so whether it settles at 1/ln 2 = {1 / math.log(2):.3f} needs runs beyond "
                f"t = {tN} N",
            ),
        )
    else:
        out["alpha"] = (
            "one alpha",
            Finding(
                "One exponent alpha relates the late times of successive sizes",
                f"no two sizes with n >= {MIN_GEN} reach a common level at t >= {LATE:g} N",
                CANNOT_DECIDE,
            ),
        )
    tests = list(an.scales.values())
    if any(t.verdict == COLLAPSES for t in tests):
        verdict = SUPPORTED
    elif all(t.verdict == DOES_NOT_COLLAPSE for t in tests):
        verdict = NOT_SUPPORTED
    else:
        verdict = CANNOT_DECIDE
    best = min(an.scales, key=lambda k: an.scales[k].s if np.isfinite(an.scales[k].s) else np.inf)
    out["scale"] = (
        "one time scale",
        Finding(
            "One of the time scales s^n, b^n, (b s)^n makes the early regime (scaled time <= "
            f"{EARLY:g}) of the {len(an.geoms)} geometries one curve",
            ", ".join(
                f"S = {t.s:.3g} against t / {SHORT_SCALE[label]} (null 95 %: {t.q95:.3g})"
                for label, t in an.scales.items()
            ),
            verdict,
            f"t / {SHORT_SCALE[best]} comes closest",
        ),
    )
    return out


def decisive_samples(an: Analysis, use, difference: float):
    """What separates two predictions ``difference`` apart at 3 errors: (the number of
    samples, the error of e needed, the sizes whose scatter it assumes: error x
    sqrt(samples), median over the last three sizes used)."""
    last = use[-3:]
    scatter = np.median(
        [math.sqrt(an.exponents[n][1][-1, -1] * an.runs[n].samples.size) for n in last]
    )
    error = difference / 3
    need = max(math.ceil((scatter / error) ** 2), 2) if error > 0 else 0
    return need, error, f"{an.gens[last[0]]}..{an.gens[last[-1]]}"


# --- the documents -----------------------------------------------------------------------


def rules_paragraph(an: Analysis, n_boot: int) -> str:
    return (
        "How the verdicts are drawn (`jaxshear.analysis`): a collapse (S, the "
        "Houdayer-Hartmann quality of ln(1 - <rho>) against ln(scaled time)) is tested "
        f"against its split-half null (`collapse_test`: S between two random halves of the "
        f"samples of every curve, {SPLITS} splits, seed 0, so the correlations along a curve "
        "are the data's own): it collapses when S lies within the null's 95 % range, does not "
        "beyond its 99.7 %, and cannot be decided between. A fit reports chi2/dof and its "
        "p-value; a form with p < 0.003 or "
        "chi2/dof > 2 is rejected and quoted with no error (accepted ones "
        "carry Birge-scaled errors). Different n are independent runs; points of one run's "
        "curve share samples, so the exponent alpha between sizes is tested with its bootstrap "
        "covariance and the power-law sums with a p-value calibrated by the bootstrap (the "
        "chi2 of the fitted form plus resampled fluctuations of the mean). Bootstraps "
        f"resample samples, seed 0: {n_boot} resamples ({CALIBRATION} for the calibrated "
        f"p-values). Two independent values differ if more than {Z_AGREE:g} combined errors "
        f"apart; an exponent drifts if it changes by more than {Z_DRIFT:g} errors."
    )


def limit_text(f: Form) -> str:
    if f.limit == (0.0, 0.0):
        return "limit 0"
    return f"limit {fmt(*f.limit)}" if f.limit else "no limit"


def form_rows(an: Analysis) -> list[str]:
    """The table of the forms of e(n), one column per range of n fitted."""
    keys = [k for k in ("all", "big") if k in an.forms]
    rows = [
        "| form | "
        + " | ".join(f"n = {an.forms[k][0][0]}..{an.forms[k][0][-1]}" for k in keys)
        + " |",
        "|---" * (1 + len(keys)) + "|",
    ]
    labels = [f.label for f in an.forms["all"][1]]
    for label in labels:
        cells_ = []
        for k in keys:
            f = next((f for f in an.forms[k][1] if f.label == label), None)
            if f is None:
                cells_.append("too few points")
                continue
            text = f"{f.fit.quality()}; {parameters(f.fit)}"
            if not f.fit.rejected:
                text += f"; {limit_text(f)}; e({an.n_ahead}) = {f.ahead:.3f}"
            cells_.append(text)
        rows.append(f"| {label} | " + " | ".join(cells_) + " |")
    return rows


def claims_table(an: Analysis, fs: dict) -> list[str]:
    sc = an.scene
    g = an.gens
    ns = list(an.ends)
    zs = [z_score(an.ends[b], an.ends[a]) for a, b in itertools.pairwise(ns)]

    def verdicts(*keys):
        return "; ".join(f"{fs[k][0]}: {fs[k][1].verdict}" for k in keys if k in fs)

    lo, hi = WINDOWS[-1]
    rows = [
        f"| claim | measured (b = {sc.branches}, s = {sc.segments}) | verdict |",
        "|---|---|---|",
        "| the slow density increase and strong size dependence of the square lattice are "
        f"seen here too | 1 - <rho> at t = {sc.t_over_N:g} N: "
        + ", ".join(f"{fmt(*an.ends[n], 4)} (n = {g[n]})" for n in ns)
        + "; each n against the one before, in combined standard errors: "
        + ", ".join(f"{z:.1f}" for z in zs)
        + f" | {verdicts('growth')} |",
    ]
    sums = ", ".join(
        f"{fmt(an.sums[n][1].exponents[0], an.sums[n][1].errors[0])} (n = {g[n]}, "
        f"{an.sums[n][1].p_text()})"
        for n in ns
    )
    rows.append(
        "| 1 - <rho> decreases as a sum of power laws with a vanishing exponent that depends "
        f"on n | the effective exponent over {lo:g} <= t/N <= {hi:g}: "
        + ", ".join(
            f"{fmt(an.exponents[n][0][-1], math.sqrt(an.exponents[n][1][-1, -1]))} (n = {g[n]})"
            for n in ns
        )
        + "; the forms in n: the table below. The slow exponent e1 of a1 t^-e1 + a2 t^-e2 at "
        f"t/N >= {LATE:g} (calibrated p): {sums} | "
        + verdicts("depends", "line", "vanish", "sum")
        + " |"
    )
    early = an.collapses["t/N"][0]
    rows.append(
        f"| the early-time regime is a single function of t/N | n >= {MIN_GEN}, scaled time "
        f"<= {EARLY:g}: "
        + "; ".join(f"{label}: {t[0].describe()}" for label, t in an.collapses.items())
        + "; successive sizes against t/N: "
        + ", ".join(
            f"({a}, {b}): S = {tests[0].s:.3g} ({tests[0].verdict})" for a, b, tests in an.pairs
        )
        + f" | {verdicts('early')} (S = {early.s:.3g}) |"
    )
    late = "; ".join(
        f"{label}: {t[1].describe()}" if t[1].points else f"{label}: no overlap of the curves"
        for label, t in an.collapses.items()
    )
    a = an.alpha
    alpha_text = ""
    if a is not None:
        alpha_text = (
            f". The exponent from successive sizes at levels reached at t >= {LATE:g} N "
            f"({a.values.size} values, claims.md): {a.values.min():.2f} to "
            f"{a.values.max():.2f}; one alpha: {a.one.quality()}; "
            + "; ".join(
                f"alpha = {label} = {v:.3f}: chi2 = {c:.1f} for {d} degrees of freedom "
                f"({p_text(p)})"
                for label, (v, c, d, p) in a.fixed.items()
            )
        )
    rows.append(
        f"| the late-time regime scales as t/N^alpha, alpha = 1/log(2) | n >= {MIN_GEN}, "
        f"scaled time >= {LATE_SCALED:g}: {late}{alpha_text} | {verdicts('late', 'alpha')} |"
    )
    return rows


def readme(an: Analysis, fs: dict, timings, n_boot) -> str:
    """docs/hierarchical/README.md: the findings, the runs and each claim's verdict."""
    lines = [
        "# The hierarchical lattice: results and verdicts",
        "",
        "Machine-written by `experiments/hierarchical/make_figures.py` from the files in "
        "`experiments/hierarchical/results/`; a test fails when it is out of date. Runs: "
        "`python experiments/hierarchical/run_all.py` (scenes `hier_b2s2`, `hier_b3s2`, "
        "`hier_b2s3` in `experiments/hierarchical/`, resumable), then `python "
        "experiments/hierarchical/make_figures.py` (this folder's `hierarchical.png`, "
        "`time_scale.png`, this page and [claims.md](claims.md), the full tables). Diamond "
        "lattice, densities on bonds, uniform on [0, 1), exact 20-bit arithmetic. The cost "
        "per step: [../hierarchical-cost.md](../hierarchical-cost.md).",
        "",
        findings_block([f for _label, f in fs.values()]).rstrip("\n"),
        "",
        rules_paragraph(an, n_boot),
        "",
        "| geometry (b, s) | generations n | samples | to | wall time on this machine "
        "(2 cores, results/timings.json) |",
        "|---|---|---|---|---|",
    ]
    recorded = {row["scene"]: row for row in timings if not row.get("smoke")}
    for name, (sc, rs, _) in an.geoms.items():
        gens = [round(math.log(n, sc.segments)) for n in rs]
        ns = list(rs)
        row = recorded.get(name)
        wall = "not recorded"
        if row is not None:
            wall = f"{row['wall_s'] / 60:.1f} min" + (
                " (the last part, resumed; the first part's time was not recorded)"
                if row["resumed"]
                else ""
            )
        lines.append(
            f"| ({sc.branches}, {sc.segments}) | {gens[0]}..{gens[-1]} (N = {ns[0]}..{ns[-1]}) "
            f"| {', '.join(str(r.samples.size) for r in rs.values())} | t = {sc.t_over_N:g} N "
            f"| {wall} |"
        )
    lines += [
        "",
        "![1 - <rho> on the hierarchical lattice](hierarchical.png)",
        "",
        "## The paper's claims (PRL 84, 3851, last paragraph)",
        "",
        *claims_table(an, fs),
    ]
    if "all" in an.forms:
        lo, hi = WINDOWS[-1]
        lines += [
            "",
            f"The effective exponent e ({lo:g} <= t/N <= {hi:g}) against n: each form fitted "
            "with its chi2/dof and p-value (different n are independent runs); e("
            f"{an.n_ahead}) is each accepted form's value {PREDICT_AHEAD} generations beyond "
            "the data.",
            "",
            *form_rows(an),
        ]
    scale = fs["scale"][1]
    lines += [
        "",
        "Which size sets the time scale (all three geometries, scaled time <= "
        f"{EARLY:g}; [time_scale.png](time_scale.png)): "
        + "; ".join(f"t / {label}: {t.describe()}" for label, t in an.scales.items())
        + f". One time scale for the geometries: {scale.verdict} ({scale.detail}).",
        "",
        "![time scales](time_scale.png)",
    ]
    open_ = [
        f"- {f.claim}: {f.detail}."
        for key, (_label, f) in fs.items()
        if f.detail and (f.verdict == CANNOT_DECIDE or key == "alpha")
    ]
    if open_:
        lines += ["", "## What would decide the open questions", "", *open_]
    return "\n".join(lines) + "\n"


def claims_md(an: Analysis, fs: dict, partial: str, n_boot: int) -> str:
    """docs/hierarchical/claims.md: the findings and every table behind them."""
    sc = an.scene
    s = sc.segments
    g = an.gens
    lines = ["# The hierarchical lattice: the paper's claims against the runs", ""]
    if partial:
        lines += [f"hier_b2s2.nc is {partial}: its run has not finished.", ""]
    lines += [
        "Machine-written by `experiments/hierarchical/make_figures.py` from the files in "
        "`experiments/hierarchical/results/` (a test fails when it is out of date). "
        f"Diamond lattice, b = {sc.branches} branches of s = {s} bonds, N = s^n, "
        f"to t = {sc.t_over_N:g} N; errors are standard errors (bootstrap over samples where "
        "stated).",
        "",
        findings_block([f for _label, f in fs.values()]).rstrip("\n"),
        "",
        rules_paragraph(an, n_boot),
        "",
        "## Collapses",
        "",
        f"Collapse tests of ln(1 - <rho>) (n >= {MIN_GEN}) over the ranges of the scaled time "
        "stated (the whole range holds the same points for every scaling, so one null serves "
        "its column):",
        "",
        f"| scaling | early (scaled time <= {EARLY:g}) | late (scaled time >= "
        f"{LATE_SCALED:g}) | all |",
        "|---|---|---|---|",
    ]
    for label, tests in an.collapses.items():
        lines.append(
            f"| {label} | "
            + " | ".join(t.describe() if t.points else "no overlap of the curves" for t in tests)
            + " |"
        )
    lines += [
        "",
        "Successive sizes (each pair its own collapse test): how the collapse between "
        "neighbours changes with n.",
        "",
        "| generations | " + " | ".join(label for label, *_ in PAIR_TESTS) + " |",
        "|---" * (1 + len(PAIR_TESTS)) + "|",
    ]
    for a, b, tests in an.pairs:
        lines.append(
            f"| n = {a}, {b} | "
            + " | ".join(t.describe() if t.points else "no overlap" for t in tests)
            + " |"
        )
    (lo0, hi0), (lo1, hi1) = WINDOWS
    lines += [
        "",
        "## The decay at late times",
        "",
        "The effective exponent e = -d ln(1 - <rho>) / d ln t (least squares over the grid "
        "points in the window, bootstrap errors over samples) over two decades of t/N, and "
        "its change between them (the windows share samples: the error of the change is "
        "from their bootstrap covariance); 1 - <rho> at the end of the run.",
        "",
        f"| n | N | samples | e, {lo0:g} <= t/N <= {hi0:g} | e, {lo1:g} <= t/N <= {hi1:g} | "
        f"change (errors) | 1 - <rho> at t = {sc.t_over_N:g} N |",
        "|---|---|---|---|---|---|---|",
    ]
    for n, (v, c) in an.exponents.items():
        err = np.sqrt(np.diag(c))
        d = v[0] - v[1]
        de = (
            math.sqrt(max(c[0, 0] + c[1, 1] - 2 * c[0, 1], 0.0))
            if np.all(np.isfinite(v))
            else np.nan
        )
        change = f"{fmt(d, de)} ({d / de:.1f})" if np.isfinite(de) and de > 0 else "n/a"
        lines.append(
            f"| {g[n]} | {n} | {an.runs[n].samples.size} | {fmt(v[0], err[0])} | "
            f"{fmt(v[1], err[1])} | {change} | {fmt(*an.ends[n], 4)} |"
        )
    if "all" in an.forms:
        lines += [
            "",
            f"The effective exponent ({lo1:g} <= t/N <= {hi1:g}) against n, each form with its "
            f"chi2/dof and p-value; e({an.n_ahead}) is each accepted form's value "
            f"{PREDICT_AHEAD} generations beyond the data:",
            "",
            *form_rows(an),
        ]
    lines += [
        "",
        f"Power-law sums fitted to 1 - <rho> at t/N >= {LATE:g} (exponents on log-spaced grids "
        f"from {EXPONENT_GRID[0]:g} to {EXPONENT_GRID[-1]:g}, {EXPONENT_GRID.size} values in "
        f"steps of {100 * (EXPONENT_GRID[1] / EXPONENT_GRID[0] - 1):.0f} % (so a smaller "
        f"error of e1 or e2 is not resolved), refined {REFINE}-fold for a single power law; "
        "amplitudes >= 0; chi2 with per-point "
        "errors, which are correlated along the curve, so the p-value is calibrated by the "
        f"bootstrap, {CALIBRATION} resamples; exponent errors from the same resamples, quoted "
        "only for a form not rejected): one power law a t^-e, and a1 t^-e1 + a2 t^-e2.",
        "",
        "| n | N | a t^-e: e | its fit | e1 (slow) | e2 (fast) | a1 t^-e1 + a2 t^-e2: its fit |",
        "|---|---|---|---|---|---|---|",
    ]
    for n, (one, two) in an.sums.items():

        def ex(f, i):
            return fmt(f.exponents[i], None if f.rejected else f.errors[i])

        lines.append(
            f"| {g[n]} | {n} | {ex(one, 0)} | {one.quality()} | {ex(two, 0)} | {ex(two, 1)} | "
            f"{two.quality()} |"
        )
    a = an.alpha
    lines += [
        "",
        "## The exponent alpha between successive sizes",
        "",
        f"For levels y of 1 - <rho> that both sizes reach at t >= {LATE:g} N (n >= {MIN_GEN}), "
        f"alpha = ln(t_(n+1)(y) / t_n(y)) / ln {s}, t_n(y) the crossing time (interpolated in "
        "log t and log y). If 1 - <rho> is a function of t / N^alpha, every alpha is the same. "
        "The errors and the covariance of all alphas come from one bootstrap (every size "
        f"resampled on its own, {n_boot} resamples): the levels of a pair share samples, and so "
        "do pairs with a size in common.",
        "",
    ]
    if a is None:
        lines.append(f"No two sizes reach a common level at t >= {LATE:g} N.")
    else:
        err = np.sqrt(np.diag(a.cov))
        lines += ["| sizes | level y | t_n(y) / N | alpha |", "|---|---|---|---|"]
        for (n1, _n2, y), tn, v, e in zip(a.specs, a.t_over_n, a.values, err, strict=True):
            lines.append(f"| n = {g[n1]}, {g[n1] + 1} | {y:.4f} | {tn:.3g} | {fmt(v, e)} |")
        lines += [
            "",
            f"- one alpha for all: {a.one.quality()}"
            + (
                ""
                if a.one.rejected
                else f", weighted mean {fmt(a.one.value('c'), a.one.error('c'))}"
            )
            + ": "
            + (NOT_SUPPORTED if a.one.rejected else SUPPORTED),
        ]
        for label, (v, c, d, p) in a.fixed.items():
            lines.append(
                f"- alpha = {label} = {v:.3f}: chi2 = {c:.1f} for {d} degrees of freedom "
                f"({p_text(p)}): " + (NOT_SUPPORTED if p < P_REJECT else SUPPORTED)
            )
        lines.append(
            "- the drift with the level (later times) within each pair, one constant per pair "
            "and the change from the first level to the last: "
            + "; ".join(
                f"n = {g[n1]}, {g[n1] + 1}: {f.quality()}, change {fmt(r, e)}"
                for n1, _n2, f, r, e in a.pairs
            )
        )
    lines += [
        "",
        "## Which size sets the time scale",
        "",
        "Time scale across geometries (b, s) = "
        + ", ".join(f"({g_[0].branches}, {g_[0].segments})" for g_ in an.geoms.values())
        + ": collapse tests of 1 - <rho> against t / X over every size of every geometry, "
        f"scaled time <= {EARLY:g}:",
        "",
    ]
    for label, t in an.scales.items():
        lines.append(f"- t / {label}: {t.describe()}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, default=HERE / "results")
    p.add_argument(
        "--docs",
        type=Path,
        default=None,
        help="output folder (default: docs/hierarchical/ for the results beside this script, "
        "RESULTS/docs/ for any other results)",
    )
    p.add_argument("--boot", type=int, default=200, help="bootstrap resamples (seed 0)")
    p.add_argument("--no-figures", action="store_true", help="write README.md and claims.md only")
    args = p.parse_args(argv)
    args.docs = figures_output(args.results, args.docs, "hierarchical")
    args.docs.mkdir(parents=True, exist_ok=True)
    main_run = load(args.results, "hier_b2s2")
    if main_run is None:
        raise SystemExit(f"no {args.results / 'hier_b2s2.nc'}: run run_all.py first")
    scene, runs, partial = main_run
    geoms = {name: load(args.results, name) for name in ("hier_b2s2", "hier_b3s2", "hier_b2s3")}
    geoms = {k: v for k, v in geoms.items() if v is not None}
    an = analyse(scene, runs, geoms, args.boot)
    fs = findings(an)
    if not args.no_figures:
        figure(an, partial, args.docs / "hierarchical.png")
        time_scale_figure(an, args.docs / "time_scale.png")
    (args.docs / "claims.md").write_text(claims_md(an, fs, partial, args.boot))
    timings_path = args.results / "timings.json"
    timings = json.loads(timings_path.read_text()) if timings_path.exists() else []
    (args.docs / "README.md").write_text(readme(an, fs, timings, args.boot))
    what = "README.md and claims.md" if args.no_figures else "figures, README.md and claims.md"
    print(f"wrote {what} in {args.docs}")
    return 0


# --- figures -----------------------------------------------------------------------------


def figure(an: Analysis, partial, path):
    scene, runs = an.scene, an.runs
    s = scene.segments
    fig, axes = plt.subplots(2, 3, figsize=(17, 9))
    for ax, (label, alpha) in zip(axes[0], ALPHAS.items(), strict=True):
        for n, r in runs.items():
            t, y, e = curve(r)
            x = t / n**alpha
            ax.plot(x, y, lw=1, label=f"n = {gen(n, s)} (N = {n}, {r.samples.size} samples)")
            ax.fill_between(x, y - e, y + e, alpha=0.2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel(r"$1 - \langle\rho\rangle$")
        if label in an.collapses:
            early, late, _ = an.collapses[label]
            late_text = f"{late.s:.3g} ({late.verdict})" if late.points else "no overlap"
            ax.set_title(
                f"n >= {MIN_GEN}: early S = {early.s:.3g} ({early.verdict}), late S = {late_text}",
                fontsize=7,
            )
    axes[0, 0].legend(fontsize=6)
    ax = axes[1, 0]
    for n, r in runs.items():
        keep = r.t > 0
        le = local_exponents(r.t[keep], deficit(r)[:, keep], width=5, n_boot=100, seed=0)
        x = le.centres / n
        ax.plot(x, -le.values, lw=1, label=f"n = {gen(n, s)}")
        ax.fill_between(x, -le.values - le.errors, -le.values + le.errors, alpha=0.2)
    ax.set_xscale("log")
    ax.set_xlabel("t / N")
    ax.set_ylabel(r"local exponent $-d \ln(1 - \langle\rho\rangle) / d \ln t$ (5-point windows)")
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(fontsize=6)
    ax = axes[1, 1]
    if "all" in an.forms:
        gs, forms = an.forms["all"]
        use = [n for n in an.exponents if gen(n, s) in gs]
        v = [an.exponents[n][0][-1] for n in use]
        e = [math.sqrt(an.exponents[n][1][-1, -1]) for n in use]
        ax.errorbar(gs, v, yerr=e, fmt="o", color="k", label="data")
        grid = np.linspace(gs[0], an.n_ahead, 100)
        for f in forms:
            if f.fit.rejected:
                continue
            ax.plot(
                grid,
                [evaluate(f.label, f.fit, x) for x in grid],
                lw=1,
                label=f"{f.label} ({f.fit.quality()})",
            )
        ax.legend(fontsize=6)
    lo, hi = WINDOWS[-1]
    ax.set_xlabel("generations n")
    ax.set_ylabel(f"effective exponent, {lo:g} <= t/N <= {hi:g}")
    ax.set_title("forms not rejected (p >= 0.003, chi2/dof <= 2)", fontsize=8)
    ax = axes[1, 2]
    a = an.alpha
    if a is not None:
        err = np.sqrt(np.diag(a.cov))
        for (n1, n2), group in itertools.groupby(range(len(a.specs)), key=lambda i: a.specs[i][:2]):
            idx = list(group)
            ax.errorbar(
                a.t_over_n[idx], a.values[idx], yerr=err[idx], fmt="o-", ms=3,
                label=f"n = {gen(n1, s)}, {gen(n2, s)}",
            )  # fmt: skip
        ax.axhline(1 / math.log(2), color="k", lw=0.5, ls="--", label="1/ln 2")
        ax.legend(fontsize=6)
    ax.set_xscale("log")
    ax.set_xlabel("t_n(y) / N (level y crossed by the smaller size)")
    ax.set_ylabel("alpha from successive sizes")
    fig.suptitle(
        f"hierarchical lattice b = {scene.branches}, s = {s}"
        + (f" ({partial})" if partial else ""),
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def time_scale_figure(an: Analysis, path):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, (label, x_of) in zip(axes, TIME_SCALES, strict=True):
        for sc, rs, _ in an.geoms.values():
            for n, r in rs.items():
                t, y, _e = curve(r)
                ax.plot(t / x_of(sc, n), y, lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"t / {label}")
        ax.set_ylabel(r"$1 - \langle\rho\rangle$")
        t_ = an.scales[label]
        ax.set_title(f"S (scaled time <= {EARLY:g}) = {t_.s:.3g}: {t_.verdict}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
