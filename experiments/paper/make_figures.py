"""Figures and the table of claims of PRL 84, 3851 from the netCDF files of run_all.py.

    python experiments/paper/make_figures.py                    # results/ -> docs/paper/
    python experiments/paper/make_figures.py --results R --docs D
    python experiments/paper/make_figures.py --results out/smoke/paper  # into out/smoke/paper/docs/

Writes fig2.png, fig3a.png, fig3b.png, fig4.png, variants.png, mechanisms.png and
claims.md (each claim of the paper next to what the runs measured, with bootstrap or
standard errors and the number of samples). Plotting only: the numbers come from
:mod:`jaxshear.analysis`.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import jaxshear
from jaxshear.analysis import (
    band_profile,
    collapse_quality,
    crossing_time_bootstrap,
    value_at,
)
from jaxshear.io import from_dataset, scene_of
from jaxshear.plots import partial_note

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
from scenes import collapse_verdict, figures_output  # noqa: E402

VARIANTS = [
    ("fig2_fig3", "square", "site"),
    ("variant_square_bond", "square", "bond"),
    ("variant_tilted_site", "tilted", "site"),
    ("variant_tilted_bond", "tilted", "bond"),
]


def load(results: Path, name: str):
    path = results / f"{name}.nc"
    if not path.exists():
        return None
    ds = jaxshear.open_result(path)
    return ds, scene_of(ds)


def per_size(ds, scene):
    return {int(n): from_dataset(ds, scene, int(n)) for n in ds["size"].values}


def sweeps_per_step(lattice: str, disorder: str, n: int) -> float:
    """Fraction of the lattice's cells one step refreshes: band cells / cells."""
    from jaxshear.lattice import Lattice

    lat = Lattice(lattice, disorder, n, n)
    return lat.band_cells / lat.n_cells


def errorband(ax, x, y, err, label, **kw):
    """A curve with a +- err band (points with x <= 0 or non-finite y left out)."""
    keep = np.isfinite(x) & np.isfinite(y) & (x > 0)
    e = np.where(np.isfinite(err), err, 0.0)
    (line,) = ax.plot(x[keep], y[keep], label=label, lw=1.2, **kw)
    ax.fill_between(x[keep], (y - e)[keep], (y + e)[keep], color=line.get_color(), alpha=0.25, lw=0)


def fig_observable(results_by_n, name, transform, ylabel, path, title, window=False, symlog=False):
    fig, ax = plt.subplots(figsize=(5.2, 4.0))
    sems = []
    for n, r in results_by_n.items():
        mean, sem = r.mean(name, window), r.sem(name, window)
        y, scale = transform(mean, n)
        errorband(ax, r.t / n, y, sem * scale, f"N = {n} ({r.samples.size} samples)")
        sems.append(sem[np.isfinite(sem)] * scale)
    ax.set_xscale("log")
    if symlog:
        thresh = float(np.median(np.concatenate(sems)))
        ax.set_yscale("symlog", linthresh=thresh)
        ax.axhline(0, color="k", lw=0.6)
        ax.axhspan(-thresh, thresh, color="grey", alpha=0.12, lw=0)
        ylabel += f"\n(symlog: linear within +-{thresh:.1e}, the typical SEM)"
    else:
        ax.set_yscale("log")
    ax.set_xlabel("t / N")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig_snapshots(ds, path):
    var = next(v for v in ds.data_vars if v.startswith("snapshots_N"))
    da = ds[var]
    times = da[da.dims[1]].values
    n = int(var.removeprefix("snapshots_N"))
    fig, axes = plt.subplots(1, len(times), figsize=(3.1 * len(times), 3.3))
    for ax, j in zip(np.atleast_1d(axes), range(len(times)), strict=True):
        img = da.isel({da.dims[0]: 0, da.dims[1]: j}).values
        im = ax.imshow(img.T, cmap="gray", vmin=0, vmax=1, origin="lower", interpolation="nearest")
        ax.set_title(f"t = {times[j]:.0e} = {times[j] / n:.0f} N", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=np.atleast_1d(axes).tolist(), shrink=0.8, label="density (dark: low)")
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fig_variants(loaded, n, path):
    panels = [
        ("mean_density", lambda m: 1 - m, r"$1 - \langle\rho\rangle$", False),
        ("hamming_distance", lambda m: m / n, r"$d / N$", False),
        ("band_density", lambda m: 0.5 - m, r"$0.5 - \rho_{SB}$ (window avg.)", True),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    for _name, (ds, scene) in loaded.items():
        if n not in ds["size"].values:
            continue
        r = from_dataset(ds, scene, n)
        f = sweeps_per_step(scene.lattice, scene.disorder, n)
        label = f"{scene.lattice} {scene.disorder}"
        for col, (obs, tr, ylabel, window) in enumerate(panels):
            mean, sem = r.mean(obs, window), r.sem(obs, window)
            scale = 1 / n if obs == "hamming_distance" else 1
            for row, x in enumerate((r.t / n, r.t * f)):
                errorband(axes[row, col], x, tr(mean), sem * scale, label)
                axes[row, col].set_ylabel(ylabel)
    for row, xl in enumerate(("t / N", "sweeps: t x (cells refreshed per step) / cells")):
        for col in range(3):
            ax = axes[row, col]
            ax.set_xscale("log")
            if col == 2:
                ax.set_yscale("symlog", linthresh=1e-3)
                ax.axhline(0, color="k", lw=0.6)
            else:
                ax.set_yscale("log")
            ax.set_xlabel(xl)
            ax.legend(fontsize=7)
    fig.suptitle(f"site/bond and square/tilted variants at N = {n}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def snapshot_profiles(snaps_ds):
    """Per snapshot time t: (row offsets, each snapshot sample's mean density against the
    row distance from its band, the densities of every cell), or {} without snapshots."""
    out = {}
    if snaps_ds is None:
        return out
    ds, scene = snaps_ds
    var = next(v for v in ds.data_vars if v.startswith("snapshots_N"))
    da = ds[var]
    for j, t in enumerate(da[da.dims[1]].values):
        profs, vals = [], []
        for q in range(da.shape[0]):
            field = da.isel({da.dims[0]: q, da.dims[1]: j}).values.astype(float)
            band = jaxshear.find_band(field, scene.lattice, scene.disorder)
            off, prof = band_profile(field, band.rows)
            profs.append(prof)
            vals.append(field[np.isfinite(field)])
        out[int(t)] = (off, np.array(profs), np.concatenate(vals))
    return out


def canyon(profiles, near=(1, 3), far=20) -> dict:
    """t -> (mean density near the band, its error, far from it, its error): per sample the
    mean over the row distances |offset| in ``near`` and |offset| >= ``far``, then the mean
    and standard error over the samples."""
    out = {}
    for t, (off, profs, _) in profiles.items():
        a = np.nanmean(profs[:, (np.abs(off) >= near[0]) & (np.abs(off) <= near[1])], axis=1)
        b = np.nanmean(profs[:, np.abs(off) >= far], axis=1)
        k = np.sqrt(a.size)
        out[t] = (
            float(a.mean()),
            float(a.std(ddof=1) / k) if a.size > 1 else np.nan,
            float(b.mean()),
            float(b.std(ddof=1) / k) if b.size > 1 else np.nan,
        )
    return out


def mechanisms(main, profiles, snaps_n, path):
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    ax = axes[0]
    for n, r in main.items():
        keep = r.t > 0  # no jump at t = 0
        jump = r.window["band_jump"][:, keep]
        med = np.nanmedian(jump, axis=0)
        lo, hi = np.nanpercentile(jump, [10, 90], axis=0)
        (line,) = ax.plot(r.t[keep] / n, med, label=f"N = {n}")
        ax.fill_between(r.t[keep] / n, lo, hi, color=line.get_color(), alpha=0.2)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("t / N")
    ax.set_ylabel("band jump: mean |dy| per column (rows)\nmedian and 10-90% of samples")
    ax.legend(fontsize=7)
    if profiles:
        n = snaps_n
        for t, (off, profs, vals) in profiles.items():
            axes[1].plot(off, profs.mean(axis=0), label=f"t = {t / n:.0f} N")
            axes[2].hist(
                vals,
                bins=50,
                range=(0, 1),
                histtype="step",
                density=True,
                label=f"t = {t / n:.0f} N",
            )
        samples = next(iter(profiles.values()))[1].shape[0]
        axes[1].set_xlabel("row distance from the band")
        axes[1].set_ylabel(f"mean density (N = {n}, {samples} samples)")
        axes[1].set_xlim(-30, 30)
        axes[1].legend(fontsize=7)
        axes[2].set_xlabel("density")
        axes[2].set_ylabel("probability density")
        axes[2].set_yscale("log")
        axes[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def fmt(v, e, digits=3):
    if not np.isfinite(v):
        return "n/a"
    if not np.isfinite(e):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g} +- {e:.2g}"


Z_AGREE = 2.0  # two values "agree" if they differ by at most this many combined errors


def z_score(a, b) -> float:
    """(a - b) in units of the combined standard error of two (value, error) pairs."""
    return float((a[0] - b[0]) / np.hypot(a[1], b[1]))


def power_slope(ns, values) -> tuple[float, float]:
    """Weighted least-squares slope of ln v against ln N, with its standard error, from
    (value, error) pairs (the error of ln v is error / value)."""
    x = np.log(np.asarray(ns, dtype=float))
    v = np.array([a for a, _ in values])
    w = (v / np.array([e for _, e in values])) ** 2
    xm = np.sum(w * x) / np.sum(w)
    slope = np.sum(w * (x - xm) * np.log(v)) / np.sum(w * (x - xm) ** 2)
    return float(slope), float(1 / np.sqrt(np.sum(w * (x - xm) ** 2)))


def measure(main, loaded, profiles, snaps_n, n_var) -> dict:
    """Every number of claims.md and README.md, from the runs."""
    m = {"samples": {n: r.samples.size for n, r in main.items()}}
    m["early_d"] = {}  # the smallest window-averaged d/N over 0 < t <= 0.3 N
    m["tc1"], m["fall"], m["tc2"] = {}, {}, {}
    for n, r in main.items():
        d = r.window["hamming_distance"] / n
        mean, sem = r.mean("hamming_distance", True) / n, r.sem("hamming_distance", True) / n
        k = np.flatnonzero((r.t > 0) & (r.t <= 0.3 * n))
        i = k[int(np.nanargmin(mean[k]))]
        m["early_d"][n] = (float(mean[i]), float(sem[i]))
        m["tc1"][n] = crossing_time_bootstrap(r.t / n, d, 0.9)
        m["fall"][n] = crossing_time_bootstrap(r.t / n, d, 0.01)
        m["tc2"][n] = crossing_time_bootstrap(
            r.t / n, 0.5 - r.window["band_density"], 0.0, log=False
        )
    ns = list(main)
    m["tc1_slope"] = power_slope(ns, [m["tc1"][n] for n in ns])
    m["fall_slope"] = power_slope(ns, [m["fall"][n] for n in ns])
    m["collapse"] = {}
    for obs, label, window, ranges in (
        ("hamming_distance", "d/N (window average)", True, [(0, 1), (1, 20), (20, 4000)]),
        ("mean_density", "1 - <rho>", False, [(0, 2), (2, 20), (20, 4000)]),
    ):
        rows = []
        for a, b in ranges:
            curves = []
            for n, r in main.items():
                x = r.t / n
                mean, sem = r.mean(obs, window), r.sem(obs, window)
                y = mean / n if obs == "hamming_distance" else 1 - mean
                s = sem / (n if obs == "hamming_distance" else 1)
                keep = (x > a) & (x <= b) & (y > 0)
                curves.append((np.log(x[keep]), np.log(y[keep]), s[keep] / y[keep]))
            rows.append((a, b, *collapse_quality(curves)))
        m["collapse"][label] = rows
    m["spread"] = {}  # relative spread (max - min) / mean over N, at exactly these t/N
    for obs, label, times in (
        ("hamming_distance", "d/N (window average)", SPREAD_TIMES["d"]),
        ("mean_density", "1 - <rho>", SPREAD_TIMES["deficit"]),
    ):
        rows = []
        for tn in times:
            vals = []
            for n, r in main.items():
                per = r.window[obs] / n if obs == "hamming_distance" else 1 - r.values[obs]
                vals.append(value_at(r.t, per, tn * n)[0])
            vals = np.array(vals)
            rows.append((tn, float((vals.max() - vals.min()) / vals.mean())))
        m["spread"][label] = rows
    m["violations"] = sum(
        int(np.sum(np.diff(r.values["mean_density"], axis=1) < 0)) for r in main.values()
    )
    m["late"] = {}
    for n, r in main.items():
        end = r.t[-1]
        m["late"][n] = (float(end / n), 1 - r.mean("mean_density")[-1], r.sem("mean_density")[-1])
    m["late_z"] = [z_score(m["late"][b][1:], m["late"][a][1:]) for a, b in itertools.pairwise(ns)]
    m["first"] = {n: (r.mean("band_density")[0], r.sem("band_density")[0]) for n, r in main.items()}
    m["jump_times"] = (1, 10, 100, 1000)
    m["repel"], m["shrink"] = {}, {}
    if all("band_jump" in r.window for r in main.values()):
        for n, r in main.items():
            x = r.t / n
            k = (x > 0.05) & (x <= 0.5)
            per = np.nanmean(r.window["band_jump"][:, k], axis=1) / (n / 4)
            m["repel"][n] = (float(per.mean()), float(per.std(ddof=1) / np.sqrt(per.size)))
            m["shrink"][n] = [
                value_at(r.t, r.window["band_jump"], tn * n) for tn in m["jump_times"]
            ]
    m["n_var"], m["variants"] = n_var, {}
    for _name, (ds, scene) in loaded.items():
        if n_var is None or n_var not in ds["size"].values:
            continue
        r = from_dataset(ds, scene, n_var)
        f = sweeps_per_step(scene.lattice, scene.disorder, n_var)
        row = {"samples": r.samples.size}
        for sw in SWEEPS:
            at = sw / f  # steps
            row[("deficit", sw)] = value_at(r.t, 1 - r.values["mean_density"], at)
            row[("d", sw)] = value_at(r.t, r.window["hamming_distance"] / n_var, at)
            row[("excess", sw)] = value_at(r.t, 0.5 - r.window["band_density"], at)
        m["variants"][f"{scene.lattice} {scene.disorder}"] = row
    m["canyon"] = profiles  # t -> (near, near error, far, far error)
    m["snaps_n"] = snaps_n
    return m


SPREAD_TIMES = {"deficit": (0.1, 0.5, 1, 2, 20, 200, 2000), "d": (0.1, 1, 3, 10, 20, 100)}
SWEEPS = (10, 100)  # the variants compared at exactly these sweeps
VARIANT_PAIRS = (
    ("square site", "square bond"),
    ("tilted site", "tilted bond"),
    ("square site", "tilted site"),
    ("square bond", "tilted bond"),
)
QUANTITIES = {
    "deficit": "1 - <rho>",
    "d": "d/N (window average)",
    "excess": "0.5 - rho_SB (window average)",
}


def _per_n(values, digits=3) -> str:
    return "; ".join(f"N={n}: {fmt(*v, digits)}" for n, v in values.items())


def _holds_for(ns) -> str:
    return "N = " + ", ".join(str(n) for n in ns)


def verdicts(m) -> dict:
    """Each claim's verdict, chosen from the numbers by the rule stated beside it."""
    v = {}
    ns = list(m["samples"])
    v["monotone"] = "confirmed" if m["violations"] == 0 else "not confirmed"
    low = [n for n in ns if m["first"][n][0] + Z_AGREE * m["first"][n][1] < 0.25]
    v["first"] = (
        "confirmed for every N (below half of 0.5 by more than 2 standard errors)"
        if len(low) == len(ns)
        else f"confirmed for {_holds_for(low)}"
    )
    high = [n for n in ns if m["early_d"][n][0] >= 0.95]
    order = [n for n in ns if 0.1 <= m["tc1"][n][0] <= 10]
    sl, dsl = m["tc1_slope"]
    v["tc1"] = (
        (
            "d/N >= 0.95 up to t = 0.3 N for every N"
            if len(high) == len(ns)
            else f"d/N >= 0.95 up to t = 0.3 N for {_holds_for(high)} only"
        )
        + (
            "; t_c1 of order N for every N"
            if len(order) == len(ns)
            else f"; t_c1 of order N for {_holds_for(order)}"
        )
        + (
            f"; t_c1 / N grows as N^({sl:.2f} +- {dsl:.2f})"
            if abs(sl) > Z_AGREE * dsl
            else f"; t_c1 / N independent of N within errors (N^({sl:.2f} +- {dsl:.2f}))"
        )
    )
    rep = [n for n in ns if n in m["repel"] and m["repel"][n][0] - 1 > Z_AGREE * m["repel"][n][1]]
    v["repel"] = (
        "confirmed for every N (above 1 by more than 2 standard errors)"
        if len(rep) == len(ns)
        else f"confirmed for {_holds_for(rep)}"
    )
    sl, dsl = m["fall_slope"]
    v["fall"] = (
        f"t_c2 proportional to N within errors (t/N ~ N^({sl:.2f} +- {dsl:.2f}))"
        if abs(sl) <= Z_AGREE * dsl
        else f"t_c2 of tens of N, not proportional to N: its t/N drifts as "
        f"N^({sl:.2f} +- {dsl:.2f})"
    )
    zmin = min(m["late_z"]) if m["late_z"] else np.nan
    v["late"] = (
        f"confirmed: each N above the next smaller one by at least {zmin:.1f} standard errors"
        if zmin > Z_AGREE
        else f"not for every N (smallest separation {zmin:.1f} standard errors)"
    )
    dec = []
    for n in ns:
        vals = m["shrink"].get(n, [])
        if vals and all(
            b[0] + Z_AGREE * np.hypot(a[1], b[1]) < a[0] for a, b in itertools.pairwise(vals)
        ):
            dec.append(n)
    v["shrink"] = (
        "confirmed for every N (each value below the one before by more than 2 combined errors)"
        if len(dec) == len(ns)
        else f"confirmed for {_holds_for(dec)}"
    )
    if m["canyon"]:
        above = [
            t for t, (a, ea, b, eb) in m["canyon"].items() if a - b > Z_AGREE * np.hypot(ea, eb)
        ]
        v["canyon"] = (
            "confirmed at every snapshot time (near above far by more than 2 combined errors)"
            if len(above) == len(m["canyon"])
            else "near above far by more than 2 combined errors at t = "
            + ", ".join(f"{t / m['snaps_n']:.0f} N" for t in above)
        )
    return v


def variant_comparison(m) -> list[tuple]:
    """(pair, quantity, sweeps, a, b, z, relative difference) for every compared pair."""
    rows = []
    var = m["variants"]
    for a, b in VARIANT_PAIRS:
        if a not in var or b not in var:
            continue
        for q in QUANTITIES:
            for sw in SWEEPS:
                x, y = var[a][(q, sw)], var[b][(q, sw)]
                rows.append(((a, b), q, sw, x, y, z_score(x, y), (x[0] - y[0]) / y[0]))
    return rows


def claims(m, timings) -> str:
    v = verdicts(m)
    samples = ", ".join(f"{k} (N={n})" for n, k in m["samples"].items())
    lines = ["# PRL 84, 3851: each claim next to what jaxshear measured", ""]
    lines.append(
        "Machine-written by `experiments/paper/make_figures.py` from the files in "
        "`experiments/paper/results/` (a test fails when it is out of date). Square "
        "lattice, site disorder (the primary variant) unless stated; errors are one "
        "standard error, from a bootstrap over samples (1000 resamples) for crossing "
        "times and from the sample spread otherwise. Values at a time between grid "
        "points (t/N = 1, 10, 100, 1000; 10 and 100 sweeps) are each sample's series "
        "interpolated linearly in log t between the two grid points around it "
        "(`jaxshear.analysis.value_at`), then averaged. Every crossing time and every "
        "comparison drawn from d uses its window average (over the steps since the "
        "previous grid point). Two values agree if they differ by at most "
        f"{Z_AGREE:g} combined standard errors."
    )
    lines.append("")
    lines.append(f"Samples: {samples}.")
    lines.append("")
    lines.append("| claim (paper) | measured | verdict |")
    lines.append("|---|---|---|")
    lines.append(
        f"| d = N below t_c1 ~ N (t_c1 / N ~ 1) | smallest window-averaged d/N over "
        f"0 < t <= 0.3 N: {_per_n(m['early_d'])}. t_c1 / N, where the window-averaged "
        f"d/N first falls to 0.9: {_per_n(m['tc1'])} | {v['tc1']} |"
    )
    lines.append(
        f"| the transition regime (d and 0.5 - rho_SB fall off) ends at t_c2 ~ 20 N | "
        f"t / N where the window-averaged d/N first falls to 0.01 (a stated threshold: "
        f"its N-dependence tests t_c2 ~ N, not its prefactor): {_per_n(m['fall'])} | "
        f"{v['fall']} |"
    )
    lines.append(
        f"| the interaction turns attractive by the end of the transition regime | "
        f"t / N where the window-averaged 0.5 - rho_SB first reaches 0: "
        f"{_per_n(m['tc2'])} | see README.md |"
    )
    for label, rows in m["collapse"].items():
        parts = [f"{a} < t/N <= {b}: S = {q:.3g} ({n} points)" for a, b, q, n in rows]
        worst = collapse_verdict(max(q for *_, q, _ in rows))
        spread = ", ".join(f"{100 * x:.1f} % (t/N = {tn:g})" for tn, x in m["spread"][label])
        lines.append(
            f"| collapse of {label} against t/N | Houdayer-Hartmann quality S (about 1: "
            f"collapse within errors): {'; '.join(parts)}. Spread of the sizes' values, "
            f"(max - min) / mean over N: {spread} | "
            + "; ".join(f"{a}..{b}: {collapse_verdict(q)}" for a, b, q, _ in rows)
            + " |"
        )
        del worst
    lines.append(
        f"| <rho> increases monotonically | decreases of a sample's <rho> between grid "
        f"points: {m['violations']} (exact arithmetic) | {v['monotone']} |"
    )
    late = "; ".join(f"N={n}, t={tn:g}N: {fmt(a, e)}" for n, (tn, a, e) in m["late"].items())
    zs = ", ".join(f"{z:.1f}" for z in m["late_z"])
    lines.append(
        f"| relaxation slower for larger N at late times | 1 - <rho> at the end of the "
        f"run: {late}; each N against the next smaller one, in combined standard "
        f"errors: {zs} | {v['late']} |"
    )
    if m["repel"]:
        lines.append(
            f"| successive bands repel at early times | mean band jump (shortest periodic "
            f"distance per column) over 0.05 < t/N <= 0.5, in units of W/4 (its value for "
            f"independent bands; > 1: repelled): {_per_n(m['repel'])} | {v['repel']} |"
        )
        times = ", ".join(str(t) for t in m["jump_times"])
        shrink = "; ".join(
            f"N={n}: " + ", ".join(fmt(*x, 2) for x in vals) for n, vals in m["shrink"].items()
        )
        lines.append(
            f"| the band's jumps get smaller as time grows | window-averaged mean band jump "
            f"(rows per column) at t/N = {times}: {shrink} | {v['shrink']} |"
        )
    lines.append(
        f"| the first band's mean density is much less than 0.5 | rho_SB(t=0): "
        f"{_per_n(m['first'])} | {v['first']} |"
    )
    if m["variants"]:
        lines.append("")
        lines.append(
            f"Variants (site/bond, square/tilted) at N = {m['n_var']}, at exactly 10 and "
            "100 sweeps (sweeps: t x cells refreshed per step / cells):"
        )
        lines.append("")
        head = [f"{QUANTITIES[q]} at {sw} sweeps" for q in QUANTITIES for sw in SWEEPS]
        lines.append("| variant | " + " | ".join(head) + " | samples |")
        lines.append("|---" * (len(head) + 2) + "|")
        for name, row in m["variants"].items():
            cells = [fmt(*row[(q, sw)]) for q in QUANTITIES for sw in SWEEPS]
            lines.append(f"| {name} | " + " | ".join(cells) + f" | {row['samples']} |")
        lines.append("")
        lines.append(
            "Pairs of variants: the difference in combined standard errors (z) and "
            "relative to the second value:"
        )
        lines.append("")
        lines.append("| pair | quantity | sweeps | z | relative difference | agree |")
        lines.append("|---|---|---|---|---|---|")
        for (a, b), q, sw, _x, _y, z, rel in variant_comparison(m):
            lines.append(
                f"| {a} / {b} | {QUANTITIES[q]} | {sw} | {z:.1f} | {100 * rel:+.1f} % | "
                f"{'yes' if abs(z) <= Z_AGREE else 'no'} |"
            )
    if m["canyon"]:
        lines.append("")
        lines.append(
            f"Canyon (N = {m['snaps_n']}, the snapshot samples): mean density at row "
            "distance 1-3 from the band and at distance >= 20 (error: over the samples):"
        )
        lines.append("")
        for t, (a, ea, b, eb) in m["canyon"].items():
            lines.append(f"- t = {t / m['snaps_n']:.0f} N: near {fmt(a, ea)}, far {fmt(b, eb)}")
        lines.append(f"- verdict: {v['canyon']}")
    if timings:
        lines.append("")
        lines.append(
            "Wall time of the committed runs on this machine (2 cores, results/timings.json):"
        )
        lines.append("")
        for row in timings:
            if not row.get("smoke"):
                lines.append(
                    f"- {row['scene']}{' (resumed)' if row['resumed'] else ''}: "
                    f"{row['wall_s'] / 60:.1f} min on {row['devices']} devices"
                )
    return "\n".join(lines) + "\n"


SCENE_WHAT = {
    "fig2_fig3": "Figs. 2, 3a, 3b and the claims; square lattice (steps -1, 0, +1), site "
    "disorder: the primary variant",
    "fig4": "Fig. 4 snapshots, square site (the first sample's; the others for the profiles)",
    "variant_square_bond": "square lattice, bond disorder",
    "variant_tilted_site": "tilted lattice (steps -1, +1), site disorder",
    "variant_tilted_bond": "tilted lattice, bond disorder",
}


def _z_list(rows) -> str:
    return ", ".join(f"{z:+.1f}" for *_, z, _rel in rows)


def readme(m, scenes, timings, rerun) -> str:
    """docs/paper/README.md: the runs, the readings, the figures and the verdicts."""
    v = verdicts(m)
    ns = list(m["samples"])
    lines = [
        "# Reproducing PRL 84, 3851 (Török, Krishnamurthy, Kertész, Roux, 2000)",
        "",
        "Machine-written by `experiments/paper/make_figures.py` from the files in "
        "`experiments/paper/results/` (and the rerun's [wall-time.json](wall-time.json)); "
        "a test fails when it is out of date. Runs: `python experiments/paper/run_all.py` "
        "(the scene files in `experiments/paper/`, results in `experiments/paper/results/`, "
        "resumable per size; `--smoke` in seconds, which the tests run), then `python "
        "experiments/paper/make_figures.py` (this folder's figures, this page and "
        "[claims.md](claims.md), the full table of numbers with their errors). Exact 20-bit "
        "arithmetic, densities uniform on [0, 1).",
        "",
        "| scene | what | sizes; samples | to | wall time here (2 cores): the committed run; "
        "the rerun |",
        "|---|---|---|---|---|",
    ]
    committed = {row["scene"]: row for row in timings if not row.get("smoke")}
    again = {row["scene"]: row for row in (rerun or {}).get("scenes", [])}
    for name, (ds, scene) in scenes.items():
        sizes = ", ".join(str(int(n)) for n in ds["size"].values)
        samples = ", ".join(str(int(k)) for k in ds["n_samples"].values)
        row = committed.get(name)
        first = "not recorded"
        if row is not None:
            first = f"{row['wall_s'] / 60:.1f} min" + (
                " (resumed: the time of its first part was not recorded)" if row["resumed"] else ""
            )
        second = f"{again[name]['wall_s'] / 60:.1f} min" if name in again else "not rerun"
        to = (
            f"t = {scene.t_over_N:g} N"
            if scene.t_over_N is not None
            else "t = " + ", ".join(f"{s:.0e}" for s in sorted(set(scene.steps)))
        )
        lines.append(
            f"| `{name}` | {SCENE_WHAT.get(name, '')} | N = {sizes}; {samples} | "
            f"{to} | {first}; {second} |"
        )
    if rerun:
        lines += [
            "",
            f"The rerun (all five scenes, {rerun['total_s'] / 60:.1f} min in all, commit "
            f"{rerun['commit']}): {rerun['conditions']}; {rerun['what']}.",
        ]
    lines += [
        "",
        "## Readings of what the paper leaves open (all configurable)",
        "",
        "- The paper puts densities on bonds but averages <rho> over sites and does not say "
        "which lattice made the figures: the primary variant is the square lattice with site "
        "disorder; the three others test the claim that they agree.",
        "- <rho>: the mean density of the cells (sites or bonds) not on the current band B_t; "
        "rho_SB: the mean density on B_t before its refresh; d: the number of columns (bond "
        "positions) where B_t differs from B_{t-1}. Figs. 3a and 3b show averages over the "
        "window of steps since the previous grid point (16 points per decade), which the "
        "paper does not specify; the per-step values are in the files too. Crossing times "
        "and comparisons drawn from d use the window average (the single-step d is much "
        "noisier).",
        "- A snapshot at t is the field after t refreshes (Fig. 4: t = 10^3 .. 10^6 at "
        "N = 256), greyscale with low density dark, as the paper's text reads (\"black lines "
        'surrounded by white").',
        "- Variants are compared against t/N and against sweeps (t x cells refreshed per "
        "step / cells), since one step refreshes a different fraction of each lattice.",
        "",
        "## Figures",
        "",
        "![Fig. 2](fig2.png) ![Fig. 3a](fig3a.png) ![Fig. 3b](fig3b.png)",
        "",
        "![Fig. 4](fig4.png)",
        "",
        "![variants](variants.png)",
        "",
        "![mechanisms](mechanisms.png)",
        "",
        "## Each claim next to what was measured",
        "",
        "Errors are one standard error (bootstrap over samples for crossing times). S is "
        "the Houdayer-Hartmann collapse quality of `jaxshear.analysis.collapse_quality` "
        "(about 1: the curves agree within their errors; much larger: they do not); the "
        "rule for its verdict: S <= 2 within errors, S <= 10 close but not within errors, "
        f"larger no collapse. Two values agree if they differ by at most {Z_AGREE:g} "
        "combined standard errors. The numbers with all their digits are in "
        "[claims.md](claims.md).",
        "",
        "| claim (paper) | measured | verdict |",
        "|---|---|---|",
    ]
    col = m["collapse"]
    dd, rho = col["d/N (window average)"], col["1 - <rho>"]
    late = ", ".join(f"{fmt(a, e)} (N = {n})" for n, (_tn, a, e) in m["late"].items())
    spread_d = ", ".join(
        f"{100 * x:.0f} % (t/N = {tn:g})" for tn, x in m["spread"]["d/N (window average)"]
    )
    sp = m["spread"]["1 - <rho>"]
    spread_rho = ", ".join(f"{100 * x:.1f} % (t/N = {tn:g})" for tn, x in sp)
    early_pct = 100 * max(x for tn, x in sp if tn <= 2)
    late_tn, late_pct = sp[-1][0], 100 * sp[-1][1]
    lines.append(
        f"| Fig. 2: at early times (t/N <~ 2) 1 - <rho> is one function of t/N; later, "
        f"strong size effects, slower relaxation for larger N | S = {rho[0][2]:.3g} over "
        f"t/N <= {rho[0][1]}, {rho[1][2]:.3g} over {rho[1][0]}..{rho[1][1]}, "
        f"{rho[2][2]:.3g} beyond; at the end of the runs (t = {m['late'][ns[0]][0]:g} N): "
        f"{late}; spread of the sizes' values (max - min) / mean: {spread_rho} | early: "
        f"{collapse_verdict(rho[0][2])} (the sizes' values agree to {early_pct:.0f} % or better up "
        f"to t/N = 2; they differ by {late_pct:.0f} % at t/N = {late_tn:g}); late: {v['late']} |"
    )
    lines.append(
        f"| <rho> increases monotonically | {m['violations']} decreases of any sample's "
        f"<rho> between grid points in any run (exact arithmetic makes it bit for bit) | "
        f"{v['monotone']} |"
    )
    first = ", ".join(f"{fmt(*m['first'][n])} (N = {n})" for n in ns)
    lines.append(
        f"| the first band (a directed polymer's ground state) has mean density much less "
        f"than 0.5 | rho_SB(t = 0): {first} "
        f"| {v['first']} |"
    )
    lines.append(
        f"| d is about N for t below t_c1 ~ N | the window-averaged d/N over 0 < t <= "
        f"0.3 N is at least {min(a for a, _ in m['early_d'].values()):.3f} (every N); it "
        f"falls to 0.9 at t_c1 = "
        + ", ".join(f"{fmt(*m['tc1'][n], 2)} N (N = {n})" for n in ns)
        + f" | {v['tc1']} |"
    )
    if m["repel"]:
        lines.append(
            "| successive bands are repelled at early times | the band's mean jump "
            "(shortest periodic distance per column) over 0.05 < t/N <= 0.5, in units of "
            "W/4 (its value for independent bands): "
            + ", ".join(f"{fmt(*m['repel'][n])} (N = {n})" for n in ns)
            + f" | {v['repel']} |"
        )
    lines.append(
        f"| a transition regime up to t_c2 ~ 20 N with good data collapse, where d and "
        f"0.5 - rho_SB fall off | window-averaged d/N against t/N: S = {dd[0][2]:.3g} "
        f"(t/N <= {dd[0][1]}), {dd[1][2]:.3g} ({dd[1][0]}..{dd[1][1]}), {dd[2][2]:.3g} "
        f"({dd[2][0]}..{dd[2][1]}); it falls to 0.01 at t/N = "
        + ", ".join(f"{fmt(*m['fall'][n], 2)} (N = {n})" for n in ns)
        + f"; the sizes' values spread by {spread_d} | collapse over {dd[1][0]}..{dd[1][1]}: "
        f"{collapse_verdict(dd[1][2])}; {v['fall']} |"
    )
    lines.append(
        "| by the end of the transition regime the interaction turns attractive | the "
        "window-averaged 0.5 - rho_SB first reaches 0 at t/N = "
        + ", ".join(f"{fmt(*m['tc2'][n])} (N = {n})" for n in ns)
        + " | consistent: rho_SB reaches the fresh-draw mean 0.5 at tens to hundreds of N; "
        "the crossing is noise-limited (errors of tens of percent), so it does not pin t_c2 |"
    )
    if m["shrink"]:
        n_show = ns[-2] if len(ns) > 1 else ns[-1]
        times = ", ".join(str(t) for t in m["jump_times"])
        lines.append(
            f"| the band's jumps get smaller as time grows | window-averaged mean jump (rows "
            f"per column) at t/N = {times}: "
            + ", ".join(fmt(*x, 2) for x in m["shrink"][n_show])
            + f" at N = {n_show} (every N in claims.md and mechanisms.png) | {v['shrink']} |"
        )
    if m["canyon"]:
        canyon = ", ".join(
            f"{fmt(a, ea)} / {fmt(b, eb)} (t = {t / m['snaps_n']:.0f} N)"
            for t, (a, ea, b, eb) in m["canyon"].items()
        )
        lines.append(
            f"| Fig. 4: homogeneous at t ~ 4N, then dense regions, the band trapped in a "
            f"canyon of high density | fig4.png shows it; the mean density 1-3 rows from the "
            f"band against >= 20 rows away (N = {m['snaps_n']}): {canyon} | {v['canyon']} |"
        )
    if m["variants"]:
        rows = variant_comparison(m)
        sb = [r for r in rows if r[0][0].split()[0] == r[0][1].split()[0]]
        st = [r for r in rows if r[0][0].split()[0] != r[0][1].split()[0]]
        agree_sb = [r for r in sb if abs(r[5]) <= Z_AGREE]
        sb_text = "; ".join(
            f"{a} / {b}, {QUANTITIES[q]} at {sw} sweeps: {fmt(*x)} / {fmt(*y)} (z = {z:+.1f})"
            for (a, b), q, sw, x, y, z, _ in sb
            if q == "deficit"
        )
        lines.append(
            f"| site and bond versions give essentially the same results | at N = "
            f"{m['n_var']}, against sweeps: {sb_text}; of the {len(sb)} site/bond comparisons "
            f"(1 - <rho>, d/N, 0.5 - rho_SB at 10 and 100 sweeps), {len(agree_sb)} agree "
            f"within errors; largest relative difference of 1 - <rho>: "
            f"{max(abs(r[6]) for r in sb if r[1] == 'deficit') * 100:.1f} % | "
            + (
                "confirmed within errors, against sweeps"
                if len(agree_sb) == len(sb)
                else "confirmed within errors, against sweeps, but for "
                + "; ".join(
                    f"{a.split()[0]} lattice, {QUANTITIES[q]} at {sw} sweeps "
                    f"({100 * rel:+.1f} %, z = {z:+.1f})"
                    for (a, b), q, sw, x, y, z, rel in sb
                    if abs(z) > Z_AGREE
                )
            )
            + " (against t/N they differ, since a bond step refreshes a smaller fraction "
            "of the lattice) |"
        )
        dz = [r for r in st if r[1] in ("d", "excess")]
        agree_st = [r for r in dz if abs(r[5]) <= Z_AGREE]
        deficit = [r for r in st if r[1] == "deficit"]
        lines.append(
            f"| the square lattice with first and second neighbours and the tilted lattice "
            f"with nearest neighbours agree qualitatively | same shapes of all three "
            f"observables against sweeps (variants.png); d/N and 0.5 - rho_SB: "
            f"{len(agree_st)} of {len(dz)} square/tilted comparisons agree within errors "
            f"(z = {_z_list(dz)}); 1 - <rho> is higher on the tilted lattice by "
            + ", ".join(f"{100 * -r[6] / (1 + r[6]):.0f} %" for r in deficit)
            + f" (z = {_z_list(deficit)}) | confirmed qualitatively, not quantitatively |"
        )
    fewest = min(m["samples"].values())
    small = [n for n, k in m["samples"].items() if k == fewest]
    lines += [
        "",
        f"{_holds_for(small)} has the fewest samples ({fewest}): its curves are the noisiest "
        "and its numbers carry the largest errors.",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, default=HERE / "results")
    p.add_argument(
        "--docs",
        type=Path,
        default=None,
        help="output folder (default: docs/paper/ for the results beside this script, "
        "RESULTS/docs/ for any other results)",
    )
    p.add_argument("--no-figures", action="store_true", help="write README.md and claims.md only")
    args = p.parse_args(argv)
    args.docs = figures_output(args.results, args.docs, "paper")
    args.docs.mkdir(parents=True, exist_ok=True)
    main_run = load(args.results, "fig2_fig3")
    if main_run is None:
        raise SystemExit(f"no {args.results / 'fig2_fig3.nc'}: run run_all.py first")
    ds, scene = main_run
    results = per_size(ds, scene)
    partial = f" ({partial_note(ds)})" if ds.attrs.get("partial") else ""
    snaps = load(args.results, "fig4")
    loaded = {name: v for name, *_ in VARIANTS if (v := load(args.results, name)) is not None}
    sizes = sorted(set.intersection(*[set(map(int, d["size"].values)) for d, _ in loaded.values()]))
    n_var = (128 if 128 in sizes else sizes[-1]) if sizes else None
    profiles = snapshot_profiles(snaps)
    snaps_n = int(snaps[0]["size"].values[0]) if snaps is not None else None
    if not args.no_figures:
        fig_observable(
            results,
            "mean_density",
            lambda m, n: (1 - m, 1),
            r"$1 - \langle\rho\rangle$",
            args.docs / "fig2.png",
            f"Fig. 2: square lattice, site disorder{partial}",
        )
        fig_observable(
            results,
            "hamming_distance",
            lambda m, n: (m / n, 1 / n),
            r"$d / N$ (window average)",
            args.docs / "fig3a.png",
            f"Fig. 3a{partial}",
            window=True,
        )
        fig_observable(
            results,
            "band_density",
            lambda m, n: (0.5 - m, 1),
            r"$0.5 - \rho_{SB}$ (window average)",
            args.docs / "fig3b.png",
            f"Fig. 3b{partial}",
            window=True,
            symlog=True,
        )
        if snaps is not None:
            fig_snapshots(snaps[0], args.docs / "fig4.png")
        if n_var is not None:
            fig_variants(loaded, n_var, args.docs / "variants.png")
        mechanisms(results, profiles, snaps_n, args.docs / "mechanisms.png")
    timings_path = args.results / "timings.json"
    timings = json.loads(timings_path.read_text()) if timings_path.exists() else []
    rerun_path = ROOT / "docs" / "paper" / "wall-time.json"
    own = args.results.resolve() == (HERE / "results").resolve()
    rerun = json.loads(rerun_path.read_text()) if own and rerun_path.exists() else None
    m = measure(results, loaded, canyon(profiles), snaps_n, n_var)
    scenes = {"fig2_fig3": main_run, **({"fig4": snaps} if snaps else {}), **loaded}
    (args.docs / "claims.md").write_text(claims(m, timings))
    (args.docs / "README.md").write_text(readme(m, scenes, timings, rerun))
    print(f"wrote {'' if args.no_figures else 'figures, '}README.md and claims.md in {args.docs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
