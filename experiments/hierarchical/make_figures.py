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
    fit_power_laws,
    local_slope,
)
from jaxshear.io import from_dataset, scene_of
from jaxshear.plots import partial_note

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
from scenes import figures_output  # noqa: E402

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
    args = p.parse_args(argv)
    args.docs = figures_output(args.results, args.docs, "hierarchical")
    args.docs.mkdir(parents=True, exist_ok=True)
    main_run = load(args.results, "hier_b2s2")
    if main_run is None:
        raise SystemExit(f"no {args.results / 'hier_b2s2.nc'}: run run_all.py first")
    scene, runs, partial = main_run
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
    fig.savefig(args.docs / "hierarchical.png", dpi=120)
    plt.close(fig)

    lines = ["# The hierarchical lattice: the paper's claims against the runs", ""]
    if partial:
        lines += [f"hier_b2s2.nc is {partial}: its run has not finished.", ""]
    lines.append(
        f"Diamond lattice, b = {scene.branches} branches of s = {s} bonds, N = s^n, "
        f"to t = {scene.t_over_N:g} N; errors are standard errors (bootstrap over "
        f"samples, {args.boot} resamples, for fitted exponents)."
    )
    lines.append("")
    lines.append(
        "Collapse quality S of ln(1 - <rho>) (about 1: collapse within errors; >> 1: "
        "none), over the ranges of the scaled time stated:"
    )
    lines.append("")
    lines += collapse_table(runs)
    big = {n: r for n, r in runs.items() if round(math.log(n, s)) >= 4}
    lines.append("")
    lines.append("The same without the smallest lattices (n >= 4):")
    lines.append("")
    lines += collapse_table(big)
    lines.append("")
    lines.append("Late-time decay (t/N >= 10) fitted to a1 t^-e1 + a2 t^-e2:")
    lines.append("")
    lines.append(
        f"| n | N | samples | e1 (slow) | e2 (fast) | effective exponent, 100 <= t/N <= 1000 "
        f"| 1 - <rho> at t = {scene.t_over_N:g} N |"
    )
    lines.append("|---|---|---|---|---|---|---|")
    for n, r in runs.items():
        gen = round(math.log(n, s))
        if gen < 2:
            continue
        e, (de1, de2) = late_fit(r, n, args.boot)
        sl, dsl = late_slope(r, n, n_boot=args.boot)
        t, y, err = curve(r)
        lines.append(
            f"| {gen} | {n} | {r.samples.size} | {e[0]:.3g} +- {de1:.2g} | "
            f"{e[1]:.3g} +- {de2:.2g} | {-sl:.3f} +- {dsl:.3f} | {y[-1]:.4g} +- {err[-1]:.2g} |"
        )

    # which of s^n, b^n, (b s)^n sets the early time scale: all geometries together
    geoms = {name: load(args.results, name) for name in ("hier_b2s2", "hier_b3s2", "hier_b2s3")}
    geoms = {k: v for k, v in geoms.items() if v is not None}
    lines.append("")
    lines.append(
        "Time scale across geometries (b, s) = "
        + ", ".join(f"({g[0].branches}, {g[0].segments})" for g in geoms.values())
        + ": collapse quality of "
        "1 - <rho> against t / X over every size of every geometry, scaled time <= 2:"
    )
    lines.append("")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, (label, x_of) in zip(
        axes,
        [
            ("s^n = N (band length)", lambda sc, n: n),
            (
                "b^n (cells / band length)",
                lambda sc, n: sc.branches ** round(math.log(n, sc.segments)),
            ),
            (
                "(b s)^n (cells)",
                lambda sc, n: (sc.branches * sc.segments) ** round(math.log(n, sc.segments)),
            ),
        ],
        strict=True,
    ):
        curves = []
        for sc, rs, _ in geoms.values():
            for n, r in rs.items():
                t, y, e = curve(r)
                x = t / x_of(sc, n)
                ax.plot(x, y, lw=0.8)
                keep = (y > 0) & (x <= 2)
                curves.append((np.log(x[keep]), np.log(y[keep]), e[keep] / y[keep]))
        q, m = collapse_quality(curves)
        lines.append(f"- t / {label}: S = {q:.3g} ({m} points)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"t / {label}")
        ax.set_ylabel(r"$1 - \langle\rho\rangle$")
        ax.set_title(f"S (scaled time <= 2) = {q:.3g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.docs / "time_scale.png", dpi=120)
    plt.close(fig)
    (args.docs / "claims.md").write_text("\n".join(lines) + "\n")
    print(f"wrote hierarchical.png, time_scale.png and claims.md in {args.docs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
