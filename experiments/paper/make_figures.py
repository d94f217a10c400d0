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
)
from jaxshear.io import from_dataset, scene_of
from jaxshear.plots import partial_note

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
from scenes import figures_output  # noqa: E402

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


def mechanisms(main, snaps_ds, path):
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
    profiles, hists = {}, {}
    if snaps_ds is not None:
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
            profiles[int(t)] = (off, np.mean(profs, axis=0))
            hists[int(t)] = np.concatenate(vals)
        n = int(var.removeprefix("snapshots_N"))
        for t, (off, prof) in profiles.items():
            axes[1].plot(off, prof, label=f"t = {t / n:.0f} N")
            axes[2].hist(
                hists[t],
                bins=50,
                range=(0, 1),
                histtype="step",
                density=True,
                label=f"t = {t / n:.0f} N",
            )
        axes[1].set_xlabel("row distance from the band")
        axes[1].set_ylabel(f"mean density (N = {n}, {da.shape[0]} samples)")
        axes[1].set_xlim(-30, 30)
        axes[1].legend(fontsize=7)
        axes[2].set_xlabel("density")
        axes[2].set_ylabel("probability density")
        axes[2].set_yscale("log")
        axes[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return profiles


def fmt(v, e, digits=3):
    if not np.isfinite(v):
        return "n/a"
    if not np.isfinite(e):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g} +- {e:.2g}"


def claims(main, loaded, profiles, snaps_n, timings, n_var) -> str:
    lines = ["# PRL 84, 3851: each claim next to what jaxshear measured", ""]
    lines.append(
        "Square lattice, site disorder (the primary variant) unless stated; errors "
        "are one standard error, from a bootstrap over samples (1000 resamples) for "
        "derived times and from the sample spread otherwise."
    )
    lines.append("")
    lines.append("| claim (paper) | measured | samples | verdict |")
    lines.append("|---|---|---|---|")
    # t_c1: d about N below t_c1 ~ N
    tc1 = []
    for n, r in main.items():
        v, e = crossing_time_bootstrap(r.t / n, r.values["hamming_distance"] / n, 0.9)
        tc1.append(f"N={n}: {fmt(v, e)}")
    lines.append(
        f"| d = N below t_c1 ~ N (t_c1 / N ~ 1) | t_c1 / N, where the mean d/N first "
        f"falls to 0.9: {'; '.join(tc1)} | {_samples(main)} | see text |"
    )
    fall = []
    for n, r in main.items():
        v, e = crossing_time_bootstrap(r.t / n, r.window["hamming_distance"] / n, 0.01)
        fall.append(f"N={n}: {fmt(v, e)}")
    lines.append(
        f"| the transition regime (d and 0.5 - rho_SB fall off) ends at t_c2 ~ 20 N | "
        f"t / N where the window-averaged d/N first falls to 0.01 (a stated threshold: "
        f"N-independence tests t_c2 ~ N, not its prefactor): {'; '.join(fall)} | "
        f"{_samples(main)} | see text |"
    )
    tc2 = []
    for n, r in main.items():
        v, e = crossing_time_bootstrap(r.t / n, 0.5 - r.window["band_density"], 0.0, log=False)
        tc2.append(f"N={n}: {fmt(v, e)}")
    lines.append(
        f"| transition regime up to t_c2 ~ 20 N; the interaction turns attractive by "
        f"its end | t_c2 / N, where the window-averaged 0.5 - rho_SB first reaches 0: "
        f"{'; '.join(tc2)} | {_samples(main)} | see text |"
    )
    for obs, label, ranges in (
        ("hamming_distance", "d/N", [(0, 1), (1, 20), (20, 4000)]),
        ("mean_density", "1 - <rho>", [(0, 2), (2, 20), (20, 4000)]),
    ):
        parts = []
        for a, b in ranges:
            curves = []
            for n, r in main.items():
                x = r.t / n
                m = r.mean(obs)
                y = m / n if obs == "hamming_distance" else 1 - m
                s = r.sem(obs) / (n if obs == "hamming_distance" else 1)
                keep = (x > a) & (x <= b) & (y > 0)
                curves.append((np.log(x[keep]), np.log(y[keep]), s[keep] / y[keep]))
            q, npts = collapse_quality(curves)
            parts.append(f"{a} < t/N <= {b}: S = {q:.3g} ({npts} points)")
        lines.append(
            f"| collapse of {label} against t/N (early and transition regimes) | "
            f"Houdayer-Hartmann quality S (about 1: collapse within errors): "
            f"{'; '.join(parts)} | {_samples(main)} | see text |"
        )
    viol = sum(int(np.sum(np.diff(r.values["mean_density"], axis=1) < 0)) for r in main.values())
    lines.append(
        f"| <rho> increases monotonically | decreases of a sample's <rho> between grid "
        f"points: {viol} (exact arithmetic) | {_samples(main)} | "
        f"{'confirmed' if viol == 0 else 'not confirmed'} |"
    )
    late = []
    for n, r in main.items():
        for tn in (400, 4000):
            k = np.flatnonzero(r.t == tn * n)
            if k.size:
                m, e = 1 - r.mean("mean_density")[k[0]], r.sem("mean_density")[k[0]]
                late.append(f"N={n}, t={tn}N: {fmt(m, e)}")
    lines.append(
        f"| relaxation slower for larger N at late times | 1 - <rho>: "
        f"{'; '.join(late)} | {_samples(main)} | see text |"
    )
    if all("band_jump" in r.window for r in main.values()):
        rep, shrink = [], []
        for n, r in main.items():
            x = r.t / n
            k = (x > 0.05) & (x <= 0.5)
            per = np.nanmean(r.window["band_jump"][:, k], axis=1) / (n / 4)
            rep.append(f"N={n}: {fmt(per.mean(), per.std(ddof=1) / np.sqrt(per.size))}")
            at = [int(np.argmin(np.abs(x - v))) for v in (1, 10, 100, 1000)]
            shrink.append(
                f"N={n}: " + ", ".join(f"{np.nanmean(r.window['band_jump'][:, i]):.2g}" for i in at)
            )
        lines.append(
            f"| successive bands repel at early times | mean band jump (shortest periodic "
            f"distance per column) over 0.05 < t/N <= 0.5, in units of W/4 (its value for "
            f"independent bands; > 1: repelled): {'; '.join(rep)} | {_samples(main)} | "
            f"see text |"
        )
        lines.append(
            f"| the band's jumps get smaller as time grows | mean band jump (rows per column) "
            f"at t/N = 1, 10, 100, 1000: {'; '.join(shrink)} | {_samples(main)} | see text |"
        )
    first = [
        f"N={n}: {fmt(r.mean('band_density')[0], r.sem('band_density')[0])}"
        for n, r in main.items()
    ]
    lines.append(
        f"| the first band's mean density is much less than 0.5 | rho_SB(t=0): "
        f"{'; '.join(first)} | {_samples(main)} | see text |"
    )
    lines.append("")
    lines.append(
        f"Variants (site/bond, square/tilted) at N = {n_var}, against sweeps (t x cells "
        "refreshed per step / cells):"
    )
    lines.append("")
    lines.append(
        "| variant | 1 - <rho> at 10 sweeps | d/N at 10 sweeps | 1 - <rho> at 100 sweeps |"
        " samples |"
    )
    lines.append("|---|---|---|---|---|")
    for _name, (ds, scene) in loaded.items():
        if n_var not in ds["size"].values:
            continue
        r = from_dataset(ds, scene, n_var)
        f = sweeps_per_step(scene.lattice, scene.disorder, n_var)
        row = [f"{scene.lattice} {scene.disorder}"]
        for obs, sw in (("mean_density", 10), ("hamming_distance", 10), ("mean_density", 100)):
            k = int(np.argmin(np.abs(r.t * f - sw)))
            m, s = r.mean(obs)[k], r.sem(obs)[k]
            row.append(fmt(1 - m, s) if obs == "mean_density" else fmt(m / n_var, s / n_var))
        row.append(str(r.samples.size))
        lines.append("| " + " | ".join(row) + " |")
    if profiles:
        lines.append("")
        lines.append(
            f"Canyon (N = {snaps_n}): mean density at row distance 1-3 from the band "
            "and at distance >= 20:"
        )
        lines.append("")
        for t, (off, prof) in profiles.items():
            near = np.nanmean(prof[(np.abs(off) >= 1) & (np.abs(off) <= 3)])
            far = np.nanmean(prof[np.abs(off) >= 20])
            lines.append(f"- t = {t / snaps_n:.0f} N: near {near:.3f}, far {far:.3f}")
    if timings:
        lines.append("")
        lines.append("Wall time of the runs on this machine (2 cores):")
        lines.append("")
        for row in timings:
            if not row.get("smoke"):
                lines.append(
                    f"- {row['scene']}{' (resumed)' if row['resumed'] else ''}: "
                    f"{row['wall_s'] / 60:.1f} min on {row['devices']} devices"
                )
    return "\n".join(lines) + "\n"


def _samples(main) -> str:
    return ", ".join(f"{r.samples.size} (N={n})" for n, r in main.items())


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
    args = p.parse_args(argv)
    args.docs = figures_output(args.results, args.docs, "paper")
    args.docs.mkdir(parents=True, exist_ok=True)
    main_run = load(args.results, "fig2_fig3")
    if main_run is None:
        raise SystemExit(f"no {args.results / 'fig2_fig3.nc'}: run run_all.py first")
    ds, scene = main_run
    results = per_size(ds, scene)
    partial = f" ({partial_note(ds)})" if ds.attrs.get("partial") else ""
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
    snaps = load(args.results, "fig4")
    if snaps is not None:
        fig_snapshots(snaps[0], args.docs / "fig4.png")
    loaded = {name: v for name, *_ in VARIANTS if (v := load(args.results, name)) is not None}
    sizes = sorted(set.intersection(*[set(map(int, d["size"].values)) for d, _ in loaded.values()]))
    n_var = (128 if 128 in sizes else sizes[-1]) if sizes else None
    if n_var is not None:
        fig_variants(loaded, n_var, args.docs / "variants.png")
    profiles = mechanisms(results, snaps, args.docs / "mechanisms.png")
    timings_path = args.results / "timings.json"
    timings = json.loads(timings_path.read_text()) if timings_path.exists() else []
    snaps_n = int(snaps[0]["size"].values[0]) if snaps is not None else None
    (args.docs / "claims.md").write_text(claims(results, loaded, profiles, snaps_n, timings, n_var))
    print(f"wrote figures and claims.md in {args.docs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
