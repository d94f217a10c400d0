"""Figures and verdicts for the hierarchical lattice (PRL 84, 3851, last paragraphs).

    python experiments/hierarchical/make_figures.py            # results/ -> docs/hierarchical/
    python experiments/hierarchical/make_figures.py --results R --docs D
    python experiments/hierarchical/make_figures.py --results out/smoke/hierarchical
        # (a smoke run's: into out/smoke/hierarchical/docs/)

The paper's claims on the hierarchical lattice: (1) the slow density increase and the
strong size dependence are seen there too; (2) 1 - <rho> decreases as a sum of power laws
with a vanishing exponent that depends on the number of generations n; (3) the early-time
regime is a single function of t/N; (4) the late-time regime scales as t/N^alpha with
alpha = 1/log(2). Writes hierarchical.png, time_scale.png and claims.md.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import jaxshear
from jaxshear.analysis import (
    bootstrap,
    collapse_quality,
    crossing_time_bootstrap,
    fit_power_laws,
    local_slope,
    value_at,
)
from jaxshear.io import from_dataset, scene_of
from jaxshear.plots import partial_note

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
from scenes import collapse_verdict, figures_output  # noqa: E402

ALPHAS = {"t/N": 1.0, "t/N^(1/ln 2)": 1 / math.log(2), "t/N^(1/log10 2)": 1 / math.log10(2)}


def load(results: Path, name: str):
    path = results / f"{name}.nc"
    if not path.exists():
        return None
    ds = jaxshear.open_result(path)
    scene = scene_of(ds)
    runs = {int(n): from_dataset(ds, scene, int(n)) for n in ds["size"].values}
    return scene, runs, partial_note(ds)  # "" for a finished run


def curve(r):
    """(t, 1 - <rho>, its standard error), t > 0."""
    keep = r.t > 0
    return r.t[keep], 1 - r.mean("mean_density")[keep], r.sem("mean_density")[keep]


def quality(runs, scale, lo=None, hi=None):
    """Collapse quality of ln(1 - <rho>) against ln(t / scale(N)), scaled range [lo, hi]."""
    curves = []
    for n, r in runs.items():
        t, y, e = curve(r)
        x = t / scale(n)
        keep = (y > 0) & (x >= (lo or 0)) & (x <= (hi or np.inf))
        curves.append((np.log(x[keep]), np.log(y[keep]), e[keep] / y[keep]))
    return collapse_quality(curves)


def collapse_table(runs) -> list[str]:
    """Markdown rows: the collapse quality of each scaling t / N^alpha, early, late, all."""
    rows = [
        "| scaling | early (scaled time <= 2) | late (scaled time >= 20) | all |",
        "|---|---|---|---|",
    ]
    for label, alpha in ALPHAS.items():

        def scale(n, alpha=alpha):
            return n**alpha

        cells = [quality(runs, scale, hi=2), quality(runs, scale, lo=20), quality(runs, scale)]
        rows.append(f"| {label} | " + " | ".join(f"{q:.3g} ({m} points)" for q, m in cells) + " |")
    return rows


def late_fit(r, n, n_boot=100):
    """Two power laws fitted to 1 - <rho> for t/N >= 10, exponents bootstrapped."""
    per = 1 - r.values["mean_density"]  # (samples, grid)
    keep = r.t >= 10 * n
    t = r.t[keep]
    grid = np.geomspace(0.002, 2.0, 80)

    def fit(x):
        m = np.nanmean(x[:, keep], axis=0)
        s = np.nanstd(x[:, keep], axis=0, ddof=1) / np.sqrt(x.shape[0])
        return fit_power_laws(t, m, s, exponents=grid)[0]

    e = fit(per)
    lows = bootstrap(per, lambda x: fit(x)[0], n_boot=n_boot)[1]
    highs = bootstrap(per, lambda x: fit(x)[1], n_boot=n_boot)[1]
    return e, (lows, highs)


def late_slope(r, n, lo=100.0, hi=1000.0, n_boot=100):
    """Effective exponent: the least-squares slope of ln(1 - <rho>) against ln t over
    lo <= t/N <= hi, with its bootstrap error over samples."""
    keep = (r.t >= lo * n) & (r.t <= hi * n)
    if keep.sum() < 2:
        return np.nan, np.nan
    lt = np.log(r.t[keep])

    def slope(per):
        y = 1 - np.nanmean(per[:, keep], axis=0)
        return np.polyfit(lt, np.log(y), 1)[0]

    value, err, _ = bootstrap(r.values["mean_density"], slope, n_boot=n_boot)
    return value, err


CHI2_RULE = 3.0  # a fit is acceptable if chi2/dof <= 1 + 3 sqrt(2/dof) (3 sigma of chi2/dof)
LATE = 10.0  # the late-time regime of the alpha test: t >= LATE N for both sizes


def chi2_ok(chi2: float, dof: int) -> bool:
    return dof > 0 and chi2 / dof <= 1 + CHI2_RULE * math.sqrt(2 / dof)


def pair_alphas(runs, s, n_boot, min_gen=4, levels_per_pair=3):
    """The late-time exponent alpha from pairs of successive sizes (N, s N): for levels y of
    1 - <rho> that both reach at t >= LATE N (their own N) and before the end of the run,
    alpha = ln(t_2(y) / t_1(y)) / ln(s) with t_i the crossing times (t_2 = (s N)^alpha
    t_1 / N^alpha if 1 - <rho> is a function of t / N^alpha); the error from the
    bootstrap errors of the two crossing times. Returns [(n, y, alpha, error)]."""
    big = {n: r for n, r in runs.items() if round(math.log(n, s)) >= min_gen}
    ns = sorted(big)
    out = []
    for n1, n2 in itertools.pairwise(ns):
        r1, r2 = big[n1], big[n2]

        def at(r, n, tn):
            return value_at(r.t, 1 - r.values["mean_density"], tn * n)[0]

        hi = min(at(r1, n1, LATE), at(r2, n2, LATE))
        lo = max(1 - r1.mean("mean_density")[-1], 1 - r2.mean("mean_density")[-1])
        if not lo < hi:
            continue
        for y in np.geomspace(hi, lo, levels_per_pair + 2)[1:-1]:
            t1, e1 = crossing_time_bootstrap(r1.t, 1 - r1.values["mean_density"], y, n_boot=n_boot)
            t2, e2 = crossing_time_bootstrap(r2.t, 1 - r2.values["mean_density"], y, n_boot=n_boot)
            a = math.log(t2 / t1) / math.log(n2 / n1)
            err = math.hypot(e1 / t1, e2 / t2) / math.log(n2 / n1)
            out.append((round(math.log(n1, s)), float(y), a, err))
    return out


def alpha_tests(alphas) -> dict:
    """A single alpha (weighted mean, chi2 of the alphas around it) and the fixed values
    1/ln 2 and 1/log10 2 (chi2 around each), with the verdicts of the chi2 rule."""
    if len(alphas) < 2:
        return {}
    a = np.array([x[2] for x in alphas])
    e = np.array([x[3] for x in alphas])
    w = 1 / e**2
    mean = float(np.sum(w * a) / np.sum(w))
    out = {"mean": (mean, float(1 / np.sqrt(np.sum(w)))), "k": a.size}
    chi2 = float(np.sum(((a - mean) / e) ** 2))
    out["single"] = (chi2, a.size - 1, chi2_ok(chi2, a.size - 1))
    for label, value in (("1/ln 2", 1 / math.log(2)), ("1/log10 2", 1 / math.log10(2))):
        c = float(np.sum(((a - value) / e) ** 2))
        out[label] = (value, c, a.size, chi2_ok(c, a.size))
    return out


def verdict_word(ok: bool) -> str:
    return "supported" if ok else "not supported"


def collapse_values(runs) -> dict:
    """label -> (early, late, all): (S, points) of each scaling t / N^alpha."""
    out = {}
    for label, alpha in ALPHAS.items():

        def scale(n, alpha=alpha):
            return n**alpha

        out[label] = (quality(runs, scale, hi=2), quality(runs, scale, lo=20), quality(runs, scale))
    return out


def collapse_rows(values) -> list[str]:
    rows = [
        "| scaling | early (scaled time <= 2) | late (scaled time >= 20) | all |",
        "|---|---|---|---|",
    ]
    for label, cells in values.items():
        rows.append(f"| {label} | " + " | ".join(f"{q:.3g} ({m} points)" for q, m in cells) + " |")
    return rows


TIME_SCALES = [
    ("s^n = N (band length)", lambda sc, n: n),
    ("b^n (cells / band length)", lambda sc, n: sc.branches ** round(math.log(n, sc.segments))),
    (
        "(b s)^n (cells)",
        lambda sc, n: (sc.branches * sc.segments) ** round(math.log(n, sc.segments)),
    ),
]


def fmt(v, e, digits=3):
    return f"{v:.{digits}g} +- {e:.2g}" if np.isfinite(e) else f"{v:.{digits}g}"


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
    p.add_argument("--boot", type=int, default=100)
    p.add_argument("--no-figures", action="store_true", help="write README.md and claims.md only")
    args = p.parse_args(argv)
    args.docs = figures_output(args.results, args.docs, "hierarchical")
    args.docs.mkdir(parents=True, exist_ok=True)
    main_run = load(args.results, "hier_b2s2")
    if main_run is None:
        raise SystemExit(f"no {args.results / 'hier_b2s2.nc'}: run run_all.py first")
    scene, runs, partial = main_run
    s = scene.segments
    geoms = {name: load(args.results, name) for name in ("hier_b2s2", "hier_b3s2", "hier_b2s3")}
    geoms = {k: v for k, v in geoms.items() if v is not None}
    if not args.no_figures:
        figure(scene, runs, partial, args.docs / "hierarchical.png")
    scales = time_scales(geoms, None if args.no_figures else args.docs / "time_scale.png")

    def gen(n):
        return round(math.log(n, s))

    collapse_all = collapse_values(runs)
    big = {n: r for n, r in runs.items() if gen(n) >= 4}
    collapse_big = collapse_values(big)
    fits = {}
    for n, r in runs.items():
        if gen(n) < 2:
            continue
        e, (de1, de2) = late_fit(r, n, args.boot)
        sl, dsl = late_slope(r, n, n_boot=args.boot)
        _t, y, err = curve(r)
        fits[n] = (e, (de1, de2), (-sl, dsl), (y[-1], err[-1]))
    alphas = pair_alphas(runs, s, args.boot)
    tests = alpha_tests(alphas)

    lines = ["# The hierarchical lattice: the paper's claims against the runs", ""]
    if partial:
        lines += [f"hier_b2s2.nc is {partial}: its run has not finished.", ""]
    lines.append(
        "Machine-written by `experiments/hierarchical/make_figures.py` from the files in "
        "`experiments/hierarchical/results/` (a test fails when it is out of date). "
        f"Diamond lattice, b = {scene.branches} branches of s = {s} bonds, N = s^n, "
        f"to t = {scene.t_over_N:g} N; errors are standard errors (bootstrap over "
        f"samples, {args.boot} resamples, for fitted exponents and crossing times)."
    )
    lines.append("")
    lines.append(
        "Collapse quality S of ln(1 - <rho>) (about 1: collapse within errors; >> 1: "
        "none), over the ranges of the scaled time stated:"
    )
    lines.append("")
    lines += collapse_rows(collapse_all)
    lines.append("")
    lines.append("The same without the smallest lattices (n >= 4):")
    lines.append("")
    lines += collapse_rows(collapse_big)
    lines.append("")
    lines.append("Late-time decay (t/N >= 10) fitted to a1 t^-e1 + a2 t^-e2:")
    lines.append("")
    lines.append(
        f"| n | N | samples | e1 (slow) | e2 (fast) | effective exponent, 100 <= t/N <= 1000 "
        f"| 1 - <rho> at t = {scene.t_over_N:g} N |"
    )
    lines.append("|---|---|---|---|---|---|---|")
    for n, (e, (de1, de2), (sl, dsl), (y, err)) in fits.items():
        lines.append(
            f"| {gen(n)} | {n} | {runs[n].samples.size} | {e[0]:.3g} +- {de1:.2g} | "
            f"{e[1]:.3g} +- {de2:.2g} | {sl:.3f} +- {dsl:.3f} | {y:.4g} +- {err:.2g} |"
        )
    lines.append("")
    lines.append(
        f"The late-time exponent alpha from successive sizes (n >= 4): for levels y of "
        f"1 - <rho> that both sizes reach at t >= {LATE:g} N, alpha = ln(t_(n+1)(y) / "
        f"t_n(y)) / ln {s}, t_n(y) the crossing time (interpolated in log t and log y, "
        "bootstrap errors). If 1 - <rho> is a function of t / N^alpha, every alpha is the "
        "same. The rule: a hypothesis fits if chi2/dof <= 1 + 3 sqrt(2/dof); the levels "
        "of one pair share samples, so their errors are correlated and the chi2 is a "
        "guide, not a p-value."
    )
    lines.append("")
    lines.append("| sizes | level y | alpha |")
    lines.append("|---|---|---|")
    for g, y, a_, e_ in alphas:
        lines.append(f"| n = {g}, {g + 1} | {y:.4f} | {fmt(a_, e_)} |")
    if tests:
        mean, dm = tests["mean"]
        chi2, dof, ok = tests["single"]
        lines.append("")
        lines.append(
            f"- one alpha for all: weighted mean {mean:.3f} +- {dm:.3f}, chi2 = {chi2:.1f} "
            f"for {dof} degrees of freedom: {verdict_word(ok)}"
        )
        for label in ("1/ln 2", "1/log10 2"):
            value, c, k, ok_ = tests[label]
            lines.append(
                f"- alpha = {label} = {value:.3f}: chi2 = {c:.1f} for {k} degrees of freedom: "
                f"{verdict_word(ok_)}"
            )
    lines.append("")
    lines.append(
        "Time scale across geometries (b, s) = "
        + ", ".join(f"({g[0].branches}, {g[0].segments})" for g in geoms.values())
        + ": collapse quality of "
        "1 - <rho> against t / X over every size of every geometry, scaled time <= 2:"
    )
    lines.append("")
    for label, (q, m_) in scales.items():
        lines.append(f"- t / {label}: S = {q:.3g} ({m_} points)")
    (args.docs / "claims.md").write_text("\n".join(lines) + "\n")
    timings_path = args.results / "timings.json"
    timings = json.loads(timings_path.read_text()) if timings_path.exists() else []
    (args.docs / "README.md").write_text(
        readme(scene, runs, geoms, collapse_big, fits, alphas, tests, scales, timings, gen)
    )
    what = "README.md and claims.md" if args.no_figures else "figures, README.md and claims.md"
    print(f"wrote {what} in {args.docs}")
    return 0


Z_AGREE = 2.0  # two values differ if they are more than this many combined errors apart


def readme(scene, runs, geoms, collapse_big, fits, alphas, tests, scales, timings, gen) -> str:
    """docs/hierarchical/README.md: the runs and each claim's verdict, by stated rules."""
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
        "| geometry (b, s) | generations n | samples | to | wall time on this machine "
        "(2 cores, results/timings.json) |",
        "|---|---|---|---|---|",
    ]
    recorded = {row["scene"]: row for row in timings if not row.get("smoke")}
    for name, (sc, rs, _) in geoms.items():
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
        "S is the Houdayer-Hartmann collapse quality of `jaxshear.analysis.collapse_quality` "
        "on ln(1 - <rho>) against ln(scaled time) (about 1: the curves agree within their "
        "errors; the rule: S <= 2 within errors, S <= 10 close, larger no collapse). Two "
        f"values differ if they are more than {Z_AGREE:g} combined standard errors apart.",
        "",
        f"| claim | measured (b = {scene.branches}, s = {scene.segments}) | verdict |",
        "|---|---|---|",
    ]
    ns = list(fits)
    ends = {n: fits[n][3] for n in ns}
    zs = [
        (ends[b][0] - ends[a][0]) / math.hypot(ends[a][1], ends[b][1])
        for a, b in itertools.pairwise(ns)
    ]
    grows = [gen(b) for (a, b), z in zip(itertools.pairwise(ns), zs, strict=True) if z > Z_AGREE]
    effs = {n: fits[n][2] for n in ns}
    lines.append(
        "| the slow density increase and strong size dependence of the square lattice are "
        f"seen here too | 1 - <rho> at t = {scene.t_over_N:g} N: "
        + ", ".join(f"{fmt(*ends[n], 4)} (n = {gen(n)})" for n in ns)
        + "; each n against the one before, in combined standard errors: "
        + ", ".join(f"{z:.1f}" for z in zs)
        + "; effective late-time exponents (below) "
        + f"{min(e for e, _ in effs.values()):.2f} to {max(e for e, _ in effs.values()):.2f} | "
        + (
            "confirmed: 1 - <rho> grows with n at every step by more than 2 standard errors"
            if len(grows) == len(zs)
            else "grows with n by more than 2 standard errors from n - 1 to n = "
            + ", ".join(str(g) for g in grows)
        )
        + " |"
    )
    x = np.array([gen(n) for n in ns], dtype=float)
    v = np.array([effs[n][0] for n in ns])
    w = 1 / np.array([effs[n][1] for n in ns]) ** 2
    xm = np.sum(w * x) / np.sum(w)
    slope = float(np.sum(w * (x - xm) * v) / np.sum(w * (x - xm) ** 2))
    dslope = float(1 / np.sqrt(np.sum(w * (x - xm) ** 2)))
    last = ns[-3:]
    lv = np.array([effs[n][0] for n in last])
    le = np.array([effs[n][1] for n in last])
    lw = 1 / le**2
    lm = np.sum(lw * lv) / np.sum(lw)
    lchi2 = float(np.sum(((lv - lm) / le) ** 2))
    flat = chi2_ok(lchi2, len(last) - 1)
    e1 = [fits[n][0][0] for n in ns]
    de1 = [fits[n][1][0] for n in ns]
    lines.append(
        "| 1 - <rho> decreases as a sum of power laws with a vanishing exponent that depends "
        "on n | the effective exponent (log-log slope over 100 <= t/N <= 1000, bootstrap "
        "errors): "
        + ", ".join(f"{fmt(*effs[n])} (n = {gen(n)})" for n in ns)
        + f"; a straight line in n has slope {slope:.4f} +- {dslope:.4f} per generation; "
        f"over n = {gen(last[0])}..{gen(last[-1])}: chi2 = {lchi2:.1f} for {len(last) - 1} "
        f"degrees of freedom around a constant. A fit of a1 t^-e1 + a2 t^-e2 at t/N >= 10 "
        f"gives a slow exponent e1 of {min(e1):.2f}-{max(e1):.2f} with errors "
        f"{min(de1):.2f}-{max(de1):.2f} | "
        + (
            "the effective exponent decreases with n"
            if slope + Z_AGREE * dslope < 0
            else "no decrease of the effective exponent with n within errors"
        )
        + (
            f"; its decrease stops within errors over n = {gen(last[0])}..{gen(last[-1])}"
            if flat
            else f"; it still decreases over n = {gen(last[0])}..{gen(last[-1])}"
        )
        + "; whether it vanishes as n -> infinity cannot be decided from n <= "
        f"{gen(ns[-1])}; the two-power-law fit does not resolve its exponents |"
    )
    early = {label: cells[0] for label, cells in collapse_big.items()}
    best = min(early, key=lambda k: early[k][0])
    lines.append(
        "| the early-time regime is a single function of t/N | n >= 4, scaled time <= 2: "
        + ", ".join(f"S = {q:.3g} against {label}" for label, (q, _m) in early.items())
        + f" | best scaling: {best}; {collapse_verdict(early[best][0])} |"
    )
    late = {label: cells[1] for label, cells in collapse_big.items()}
    late_text = ", ".join(
        f"S = {q:.3g} against {label} ({m_} points)"
        if m_
        else f"no overlap of the curves against {label}"
        for label, (q, m_) in late.items()
    )
    if tests:
        mean, dm = tests["mean"]
        chi2, dof, ok = tests["single"]
        pairs = {}
        for g, _y, a_, e_ in alphas:
            pairs.setdefault(g, []).append((a_, e_))
        rising = sum(
            1
            for v_ in pairs.values()
            if v_[-1][0] - v_[0][0] > Z_AGREE * math.hypot(v_[0][1], v_[-1][1])
        )
        fixed = "; ".join(
            f"alpha = {label} = {tests[label][0]:.2f}: chi2 = {tests[label][1]:.1f} for "
            f"{tests[label][2]} degrees of freedom"
            for label in ("1/ln 2", "1/log10 2")
        )
        lines.append(
            "| the late-time regime scales as t/N^alpha, alpha = 1/log(2) | n >= 4, scaled "
            f"time >= 20: {late_text}. The exponent from successive sizes at levels reached "
            f"at t >= {LATE:g} N ({tests['k']} values, claims.md): "
            f"{min(x[2] for x in alphas):.2f} to {max(x[2] for x in alphas):.2f}, weighted "
            f"mean {mean:.3f} +- {dm:.3f}, chi2 = {chi2:.1f} for {dof} degrees of freedom "
            f"around it; {fixed}. Within a pair of sizes alpha rises from the first level "
            f"to the last (later times) by more than 2 combined errors in {rising} of "
            f"{len(pairs)} pairs | a single alpha: {verdict_word(ok)}; alpha = 1/ln 2: "
            f"{verdict_word(tests['1/ln 2'][3])} at t <= {scene.t_over_N:g} N; alpha = "
            f"1/log10 2: {verdict_word(tests['1/log10 2'][3])} at t <= {scene.t_over_N:g} N"
            + (
                "; the exponent still drifts with time, so the scaling of later times "
                "cannot be decided from these data"
                if 2 * rising > len(pairs)
                else ""
            )
            + " |"
        )
    else:
        lines.append(
            "| the late-time regime scales as t/N^alpha, alpha = 1/log(2) | n >= 4, scaled "
            f"time >= 20: {late_text}; no two sizes reach a common level at t >= {LATE:g} N "
            "| cannot be decided from these data |"
        )
    best_scale = min(scales, key=lambda k: scales[k][0])
    lines += [
        "",
        "Which size sets the time scale (all three geometries, scaled time <= 2; "
        "[time_scale.png](time_scale.png)): "
        + "; ".join(f"t / {label}: S = {q:.3g}" for label, (q, _m) in scales.items())
        + f". The best of the three: t / {best_scale} ({collapse_verdict(scales[best_scale][0])}).",
        "",
        "![time scales](time_scale.png)",
    ]
    return "\n".join(lines) + "\n"


def figure(scene, runs, partial, path):
    s = scene.segments
    fig, axes = plt.subplots(2, 2, figsize=(12, 9))
    for ax, (label, alpha) in zip(axes.ravel()[:3], ALPHAS.items(), strict=True):
        for n, r in runs.items():
            t, y, e = curve(r)
            x = t / n**alpha
            gen = round(math.log(n, s))
            ax.plot(x, y, lw=1, label=f"n = {gen} (N = {n}, {r.samples.size} samples)")
            ax.fill_between(x, y - e, y + e, alpha=0.2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel(r"$1 - \langle\rho\rangle$")
    axes[0, 0].legend(fontsize=6)
    ax = axes[1, 1]
    for n, r in runs.items():
        t, y, _ = curve(r)
        mid, slope = local_slope(t, y)
        ax.plot(mid / n, slope, lw=1, label=f"N = {n}")
    ax.set_xscale("log")
    ax.set_xlabel("t / N")
    ax.set_ylabel(r"local slope $d \ln(1 - \langle\rho\rangle) / d \ln t$")
    ax.axhline(0, color="k", lw=0.5)
    fig.suptitle(
        f"hierarchical lattice b = {scene.branches}, s = {s}"
        + (f" ({partial})" if partial else ""),
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def time_scales(geoms, path) -> dict:
    """Which of s^n, b^n, (b s)^n sets the early time scale: label -> (S, points) over
    every size of every geometry, scaled time <= 2 (and the figure, if a path is given)."""
    out = {}
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2)) if path else (None, [None] * 3)
    for ax, (label, x_of) in zip(axes, TIME_SCALES, strict=True):
        curves = []
        for sc, rs, _ in geoms.values():
            for n, r in rs.items():
                t, y, e = curve(r)
                x = t / x_of(sc, n)
                if ax is not None:
                    ax.plot(x, y, lw=0.8)
                keep = (y > 0) & (x <= 2)
                curves.append((np.log(x[keep]), np.log(y[keep]), e[keep] / y[keep]))
        q, m = collapse_quality(curves)
        out[label] = (q, m)
        if ax is not None:
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(f"t / {label}")
            ax.set_ylabel(r"$1 - \langle\rho\rangle$")
            ax.set_title(f"S (scaled time <= 2) = {q:.3g}", fontsize=9)
    if path:
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return out


if __name__ == "__main__":
    raise SystemExit(main())
