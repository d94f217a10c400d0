"""Figures, findings and claims of PRL 84, 3851 from the netCDF files of run_all.py.

    python experiments/paper/make_figures.py                    # results/ -> docs/paper/
    python experiments/paper/make_figures.py --results R --docs D
    python experiments/paper/make_figures.py --results out/smoke/paper  # into out/smoke/paper/docs/

Writes fig2.png, fig3a.png, fig3b.png, fig4.png, variants.png, mechanisms.png, README.md
and claims.md: each claim of the paper next to what the runs measured and its verdict
(supported, not supported, cannot be decided from these data), built once per claim
(:class:`Row`) and written both into the findings block that opens each document and into
the tables below it. The statistics are :mod:`jaxshear.analysis`'s: crossings with their
interpolation systematics and bootstrap errors over samples, threshold scans, fits with
chi2/dof and p-values (corrections to scaling for t_c1), collapse tests against the
split-half null, the shuffled-field null of the canyon; seeds fixed, so that the documents
are reproduced byte for byte (tests/test_docs_current.py).
"""

from __future__ import annotations

import argparse
import itertools
import json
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
    SUPPORTED,
    CollapseTest,
    Finding,
    ShuffledNull,
    band_profile,
    collapse_test,
    constancy_test,
    crossing_with_systematics,
    findings_block,
    fit_power_corrected,
    fit_power_law,
    fit_saturating,
    fmt,
    log_curve,
    mean_sem,
    near_far,
    shuffled_field_null,
    threshold_scan,
    value_at,
    z_score,
)
from jaxshear.analysis import size_differences as analysis_size_differences
from jaxshear.files.io import from_dataset, scene_of
from jaxshear.files.plots import partial_note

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
    from jaxshear.core.lattice import Lattice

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
    row distance from its band, the densities of every cell, the fields (samples, L, W)),
    or {} without snapshots."""
    out = {}
    if snaps_ds is None:
        return out
    ds, scene = snaps_ds
    var = next(v for v in ds.data_vars if v.startswith("snapshots_N"))
    da = ds[var]
    for j, t in enumerate(da[da.dims[1]].values):
        profs, vals, fields = [], [], []
        for q in range(da.shape[0]):
            field = da.isel({da.dims[0]: q, da.dims[1]: j}).values.astype(float)
            band = jaxshear.find_band(field, scene.lattice, scene.disorder)
            off, prof = band_profile(field, band.rows)
            profs.append(prof)
            vals.append(field[np.isfinite(field)])
            fields.append(field)
        out[int(t)] = (off, np.array(profs), np.concatenate(vals), np.array(fields))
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
        for t, (off, profs, vals, _fields) in profiles.items():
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


# --- the numbers ---------------------------------------------------------------------

Z_AGREE = 2.0  # two values "agree" if they differ by at most this many combined errors
N_BOOT = 300  # bootstrap resamples of the samples for every crossing (fixed seed)
SPLITS = 200  # split-half null of every collapse test (fixed seed)
SHUFFLES = 16  # shuffled copies of each snapshot field for the canyon's null
SEED = 0
TC1_LEVEL = 0.9  # t_c1: the window-averaged d/N first falls to this
TC2_LEVELS = (0.3, 0.1, 0.03, 0.01)  # the threshold scan of the end of the transition
NEAR, FAR = (1, 3), 20  # the canyon: row distances next to the band and far from it
PREDICT_N = 2048  # the size at which the accepted t_c1 forms are compared
ALMOST = 0.05  # "essentially the same": a relative difference below this (or within errors)
COLLAPSE_RANGES = {
    "d/N (window average)": ((0, 1), (1, 20), (20, 4000)),
    "1 - <rho>": ((0, 2), (2, 20), (20, 4000)),
}
# the t/N at which successive sizes are compared, by regime (the collapse ranges' first two)
DIFF_TIMES = {
    "d/N (window average)": ((0.1, 0.2, 0.5, 1), (2, 5, 10, 20)),
    "1 - <rho>": ((0.1, 0.2, 0.5, 1, 2), (5, 10, 20)),
}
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


def per_sample_of(label):
    """The per-sample series (samples x points) of a collapse observable of one size."""
    if label.startswith("d/N"):
        return lambda r, n: r.window["hamming_distance"] / n
    return lambda r, n: 1 - r.values["mean_density"]


def size_differences(main, label, taus):
    """The differences of ln y between successive sizes at the given t/N
    (:func:`jaxshear.analysis.size_differences`)."""
    of = per_sample_of(label)
    return analysis_size_differences(
        list(main),
        [(r.t, of(r, n)) for n, r in main.items()],
        taus,
        [[tau * n for tau in taus] for n in main],
    )


def fit_sizes(kind, ns, crossings):
    """The fit ``kind`` ("power", "saturating", "corrected", "one_minus") of crossing
    times against N with stat and syst added in quadrature (sizes independent); None
    with too few finite sizes for one degree of freedom."""
    pts = [(n, c.value, c.total) for n, c in zip(ns, crossings, strict=True)]
    pts = [p for p in pts if np.isfinite(p[1]) and np.isfinite(p[2]) and p[2] > 0 and p[1] > 0]
    need = {"power": 3, "one_minus": 3, "saturating": 4, "corrected": 5}[kind]
    if len(pts) < need:
        return None
    n, y, s = (np.array(a, dtype=float) for a in zip(*pts, strict=True))
    if kind == "power":
        return fit_power_law(n, y, s)
    if kind == "one_minus":
        return fit_power_law(n, 1 - y, s) if np.all(y < 1) else None
    if kind == "saturating":
        return fit_saturating(n, y, s)
    return fit_power_corrected(n, y, s)


TC1_FORMS = (  # kind, the form in the tables, its parameter in the text, its short name
    ("power", "t_c1/N = a N^z (the previous reading, N^0.19)", "z", "a N^z"),
    ("saturating", "t_c1/N = a - b N^-x (a limit: t_c1 ~ N)", "a", "a - b N^-x"),
    ("one_minus", "t_c1/N = 1 - b N^z (the limit fixed at 1; b = exp(ln_a))", "z", "1 - b N^z"),
    (
        "corrected",
        "t_c1/N = a N^z (1 + c N^-w) (slow growth with a correction)",
        "z",
        "a N^z (1 + c N^-w)",
    ),
)


def predict(kind, fit, n) -> float:
    """A fitted t_c1 form's t_c1/N at size n."""
    p = fit.params
    if kind == "power":
        return float(np.exp(p[0]) * n ** p[1])
    if kind == "one_minus":
        return float(1 - np.exp(p[0]) * n ** p[1])
    if kind == "saturating":
        return float(p[0] - p[1] * n ** -p[2])
    return float(p[0] * n ** p[1] * (1 + p[2] * n ** -p[3]))


def fit_text(fit, name, digits=3) -> str:
    """A parameter with its Birge-scaled error and the fit's quality; for a rejected form
    the value with no error and the rejection."""
    if fit is None:
        return "too few sizes for a fit"
    if fit.rejected:
        return f"{name} = {fit.value(name):.{digits}g}, no error: rejected ({fit.brief()})"
    return f"{name} = {fmt(fit.value(name), fit.error(name), digits)} ({fit.brief()})"


@dataclass(frozen=True)
class CanyonPoint:
    """One snapshot time: the near and far densities (mean, error over the fields) and
    the excess against its shuffled-field null."""

    t: int
    near: tuple
    far: tuple
    null: ShuffledNull | None
    fields: int

    @property
    def above(self) -> bool:
        n = self.null
        return n is not None and np.isfinite(n.z) and n.z > Z_AGREE


def canyon(profiles, scene) -> list[CanyonPoint]:
    """Per snapshot time, the mean density at row distance NEAR from the band and at >=
    FAR (FAR at most a quarter of the width), each the mean and standard error over the
    snapshot fields, and the near-minus-far excess against the same excess in SHUFFLES
    shuffled copies of each field, each with its own minimal path
    (:func:`jaxshear.analysis.shuffled_field_null`; site disorder only)."""
    out = []
    for j, (t, (off, profs, _vals, fields)) in enumerate(profiles.items()):
        far = min(FAR, fields.shape[-1] // 4)
        a, b = near_far(off, profs, NEAR, far)
        null = None
        if scene.disorder == "site":
            null = shuffled_field_null(
                fields, scene.lattice, scene.disorder, SHUFFLES, SEED + j, NEAR, far
            )
        out.append(CanyonPoint(t, mean_sem(a), mean_sem(b), null, int(fields.shape[0])))
    return out


def measure(main, loaded, canyon_points, snaps_n, n_var) -> dict:
    """Every number of claims.md and README.md, from the runs."""
    ns = list(main)
    m = {"samples": {n: r.samples.size for n, r in main.items()}}
    m["early_d"] = {}  # the smallest window-averaged d/N over 0 < t <= 0.3 N
    m["tc1"], m["scan"], m["attract"] = {}, {}, {}
    cross = {"log_x": True, "n_boot": N_BOOT, "seed": SEED}
    for n, r in main.items():
        d = r.window["hamming_distance"] / n
        mean, sem = mean_sem(d)
        k = np.flatnonzero((r.t > 0) & (r.t <= 0.3 * n))
        i = k[int(np.nanargmin(mean[k]))]
        m["early_d"][n] = (float(mean[i]), float(sem[i]))
        m["tc1"][n] = crossing_with_systematics(r.t / n, d, TC1_LEVEL, log_y=True, **cross)
        m["scan"][n] = threshold_scan(r.t / n, d, TC2_LEVELS, log_y=True, **cross)
        excess = 0.5 - r.window["band_density"]
        m["attract"][n] = crossing_with_systematics(r.t / n, excess, 0.0, log_y=False, **cross)
    m["tc1_fits"] = {kind: fit_sizes(kind, ns, [m["tc1"][n] for n in ns]) for kind, *_ in TC1_FORMS}
    m["scan_fits"] = {}
    for j, level in enumerate(TC2_LEVELS):
        crossings = [m["scan"][n][j] for n in ns]
        power = fit_sizes("power", ns, crossings)
        ok = [c for c in crossings if np.isfinite(c.value) and c.total > 0]
        const = (
            constancy_test([c.value for c in ok], [c.total for c in ok]) if len(ok) >= 2 else None
        )
        m["scan_fits"][level] = (power, const)
    m["attract_fit"] = fit_sizes("power", ns, [m["attract"][n] for n in ns])
    m["collapse"], m["differences"] = {}, {}
    for label, ranges in COLLAPSE_RANGES.items():
        of = per_sample_of(label)
        rows = []
        for a, b in ranges:
            curves = []
            for n, r in main.items():
                x = r.t / n
                keep = (x > a) & (x <= b)
                curves.append((np.log(x[keep]), of(r, n)[:, keep]))
            rows.append((a, b, collapse_test(curves, log_curve, splits=SPLITS, seed=SEED)))
        m["collapse"][label] = rows
        m["differences"][label] = [
            size_differences(main, label, taus) for taus in DIFF_TIMES[label]
        ]
    m["violations"] = sum(
        int(np.sum(np.diff(r.values["mean_density"], axis=1) < 0)) for r in main.values()
    )
    m["late"] = {}
    for n, r in main.items():
        v, e = mean_sem(1 - r.values["mean_density"][:, -1])
        m["late"][n] = (float(r.t[-1] / n), v, e)
    m["late_z"] = [z_score(m["late"][b][1:], m["late"][a][1:]) for a, b in itertools.pairwise(ns)]
    m["first"] = {n: mean_sem(r.values["band_density"][:, 0]) for n, r in main.items()}
    m["jump_times"] = (1, 10, 100, 1000)
    m["repel"], m["shrink"] = {}, {}
    if all("band_jump" in r.window for r in main.values()):
        for n, r in main.items():
            x = r.t / n
            k = (x > 0.05) & (x <= 0.5)
            m["repel"][n] = mean_sem(np.nanmean(r.window["band_jump"][:, k], axis=1) / (n / 4))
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
    m["canyon"] = canyon_points
    m["snaps_n"] = snaps_n
    return m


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


# --- the verdicts: one structure per claim, written into the findings and the tables ---


@dataclass(frozen=True)
class Row:
    """One claim of the paper: its words (``paper``), what was measured (``measured``, the
    table's text) and the finding (number, verdict, detail) that the findings block and
    the table's verdict column are both written from."""

    key: str
    paper: str
    measured: str
    finding: Finding

    def verdict_cell(self) -> str:
        f = self.finding
        return f"**{f.verdict}**" + (f": {f.detail}" if f.detail else "")


def _holds_for(ns) -> str:
    return ("N = " + ", ".join(str(n) for n in ns)) if ns else "no N"


def _range(ns) -> str:
    return f"N = {ns[0]}-{ns[-1]}" if len(ns) > 1 else f"N = {ns[0]}"


def _ends(values, unit="", digits=3) -> str:
    """'a (N = 32) to b (N = 512)' from {N: (value, error)}."""
    ns = list(values)
    a, b = values[ns[0]], values[ns[-1]]
    if len(ns) == 1:
        return f"{fmt(*a, digits)}{unit} (N = {ns[0]})"
    return f"{fmt(*a, digits)}{unit} (N = {ns[0]}) to {fmt(*b, digits)}{unit} (N = {ns[-1]})"


def _span(values, unit="") -> str:
    """'from a (N = 32) to b (N = 64)': the smallest and largest of {N: (value, error)}."""
    lo = min(values, key=lambda n: values[n][0])
    hi = max(values, key=lambda n: values[n][0])
    return (
        f"from {fmt(*values[lo])}{unit} (N = {lo}) to {fmt(*values[hi])}{unit} (N = {hi}) "
        f"over N = {min(values)}-{max(values)}"
    )


def _cross(c, digits=3) -> str:
    return fmt(c.value, c.stat, digits, syst=c.syst)


def _cross_ends(crossings) -> str:
    ns = list(crossings)
    a, b = crossings[ns[0]], crossings[ns[-1]]
    if len(ns) == 1:
        return f"{_cross(a)} (N = {ns[0]})"
    return f"{_cross(a)} (N = {ns[0]}) to {_cross(b)} (N = {ns[-1]})"


def _null_text(ct) -> str:
    return f"S = {ct.s:.3g} against the split-half null's 99.7 % point {ct.q997:.3g}"


def _collapse(m, label, a) -> CollapseTest:
    return next(ct for lo, _hi, ct in m["collapse"][label] if lo == a)


def _shrinks(fit) -> bool:
    return fit is not None and not fit.rejected and fit.value("z") + Z_AGREE * fit.error("z") < 0


def _z_of(fit) -> str:
    return f"N^({fit.value('z'):.3g} +- {fit.error('z'):.2g})"


def row_early_collapse(m, ns) -> Row:
    ct = _collapse(m, "1 - <rho>", 0)
    sd = m["differences"]["1 - <rho>"][0]
    joint = sd.joint if sd is not None else None
    measured = f"at {_range(ns)} {ct.describe()}"
    if joint is not None:
        measured += (
            f"; the differences of ln(1 - <rho>) between successive sizes at t/N = "
            f"{', '.join(f'{x:g}' for x in sd.joint_taus)} scale as "
            + (_z_of(joint) if not joint.rejected else "a power law that is rejected")
            + f" ({joint.brief()}, full covariance)"
        )
    if ct.verdict == COLLAPSES:
        verdict, detail = SUPPORTED, "the curves collapse within errors at these sizes"
    elif joint is None or joint.rejected:
        verdict = CANNOT_DECIDE
        detail = "no size-difference fit; more sizes or samples would decide"
    elif _shrinks(joint):
        verdict = SUPPORTED
        z, e = joint.value("z"), joint.error("z")
        detail = "not within errors at these sizes; the corrections vanish " + (
            "as O(1/N)"
            if abs(z + 1) <= Z_AGREE * e
            else f"as N^{z:.2f}, {abs(z + 1) / e:.1f} standard errors "
            + ("slower" if z > -1 else "faster")
            + " than 1/N"
        )
    else:
        verdict, detail = NOT_SUPPORTED, "the differences between sizes do not shrink with N"
    short = f"{_null_text(ct)} at {_range(ns)}"
    if joint is not None and not joint.rejected:
        short += f", but the differences between successive sizes shrink as {_z_of(joint)}"
    return Row(
        "early",
        "Fig. 2: at early times (t/N <~ 2) 1 - <rho> is one function of t/N",
        measured,
        Finding(
            "At early times (t/N <= 2) 1 - <rho> tends to one function of t/N as N grows",
            short,
            verdict,
            detail,
        ),
    )


def row_late(m, ns) -> Row:
    zmin = min(m["late_z"]) if m["late_z"] else np.nan
    late = {n: (v, e) for n, (_tn, v, e) in m["late"].items()}
    tn = m["late"][ns[0]][0]
    col = m["collapse"]["1 - <rho>"]
    measured = (
        f"{m['violations']} decreases of any sample's <rho> between grid points in any run "
        f"(exact arithmetic makes it bit for bit); 1 - <rho> at t = {tn:g} N: "
        + ", ".join(f"{fmt(v, e)} (N = {n})" for n, (v, e) in late.items())
        + "; each N against the next smaller one, in combined standard errors: "
        + ", ".join(f"{z:.1f}" for z in m["late_z"])
        + "; against t/N: "
        + "; ".join(f"{a} < t/N <= {b}: {ct.describe()}" for a, b, ct in col[1:])
    )
    ok = m["violations"] == 0 and np.isfinite(zmin) and zmin > Z_AGREE
    verdict = SUPPORTED if ok else (CANNOT_DECIDE if m["violations"] == 0 else NOT_SUPPORTED)
    detail = (
        f"each N above the next smaller one by at least {zmin:.1f} standard errors"
        if np.isfinite(zmin)
        else "a single size"
    )
    short = (
        f"{m['violations']} decreases of any sample's <rho>; at t = {tn:g} N, 1 - <rho> = "
        f"{_ends(late)}"
    )
    return Row(
        "late",
        "<rho> increases monotonically; later, strong size effects: slower relaxation for larger N",
        measured,
        Finding(
            "<rho> rises monotonically, and at late times more slowly for larger N",
            short,
            verdict,
            detail,
        ),
    )


def row_first(m, ns) -> Row:
    low = [n for n in ns if m["first"][n][0] + Z_AGREE * m["first"][n][1] < 0.25]
    verdict = SUPPORTED if len(low) == len(ns) else CANNOT_DECIDE
    detail = (
        "below half of 0.5 by more than 2 standard errors at every N"
        if verdict == SUPPORTED
        else f"below half of 0.5 by more than 2 standard errors for {_holds_for(low)} only"
    )
    return Row(
        "first",
        "the first band (a directed polymer's ground state) has mean density much less than 0.5",
        "rho_SB(t = 0): " + ", ".join(f"{fmt(*m['first'][n])} (N = {n})" for n in ns),
        Finding(
            "The first band's mean density is far below 0.5",
            f"rho_SB(0) = {_ends(m['first'])}",
            verdict,
            detail,
        ),
    )


def row_tc1(m, ns) -> Row:
    fits = m["tc1_fits"]
    high = [n for n in ns if m["early_d"][n][0] >= 0.95]
    early = (
        "d/N >= 0.95 up to t = 0.3 N for every N"
        if len(high) == len(ns)
        else f"d/N >= 0.95 up to t = 0.3 N for {_holds_for(high)} only"
    )
    forms = "; ".join(f"{text}: {fit_text(fits[kind], name)}" for kind, text, name, _ in TC1_FORMS)
    measured = (
        "smallest window-averaged d/N over 0 < t <= 0.3 N: "
        + ", ".join(f"{fmt(*m['early_d'][n])} (N = {n})" for n in ns)
        + f"; t_c1/N where it first falls to {TC1_LEVEL:g} (stat +- syst): "
        + ", ".join(f"{_cross(m['tc1'][n])} (N = {n})" for n in ns)
        + f"; {early}; fits (stat and syst added in quadrature): {forms}"
    )
    power, sat, corr = fits["power"], fits["saturating"], fits["corrected"]
    grows = (
        corr is not None and not corr.rejected and abs(corr.value("z")) > Z_AGREE * corr.error("z")
    )
    accepted = [
        (kind, short)
        for kind, _text, _name, short in TC1_FORMS
        if kind != "power" and fits[kind] is not None and not fits[kind].rejected
    ]
    predictions = ", ".join(
        f"{predict(kind, fits[kind], PREDICT_N):.3g} ({short})" for kind, short in accepted
    )
    last = m["tc1"][ns[-1]]
    if sat is None:
        verdict, detail = CANNOT_DECIDE, "too few sizes for the corrections-to-scaling fits"
    elif not sat.rejected and not grows:
        verdict = SUPPORTED
        detail = f"t_c1/N tends to a = {fmt(sat.value('a'), sat.error('a'))}"
    elif not sat.rejected and grows:
        verdict = CANNOT_DECIDE
        detail = (
            f"a limit and a slow growth fit equally; t_c1 at N = {PREDICT_N} would decide: the "
            f"accepted forms predict t_c1/N = {predictions} there, against an error of "
            f"{last.total:.2g} at N = {ns[-1]}"
        )
    elif power is not None and not power.rejected:
        verdict, detail = NOT_SUPPORTED, "t_c1/N grows as a power of N"
    else:
        verdict, detail = CANNOT_DECIDE, "none of the forms fits"
    short = f"t_c1/N = {_cross_ends(m['tc1'])} (stat +- syst)"
    if power is not None:
        short += "; the pure power law is " + (
            f"rejected ({power.brief()})"
            if power.rejected
            else f"accepted ({fit_text(power, 'z')})"
        )
    if sat is not None and not sat.rejected:
        short += f", while a - b N^-x fits with a = {fmt(sat.value('a'), sat.error('a'))}"
    if corr is not None and not corr.rejected:
        short += (
            f" and a N^z (1 + c N^-w) with z = {fmt(corr.value('z'), corr.error('z'))} "
            f"({corr.brief()})"
        )
    return Row(
        "tc1",
        "d is about N for t below t_c1 ~ N",
        measured,
        Finding(
            f"The crossover t_c1 (d/N falls to {TC1_LEVEL:g}) is proportional to N at large N",
            short,
            verdict,
            detail,
        ),
    )


def row_jumps(m, ns) -> Row:
    rep = [n for n in ns if n in m["repel"] and m["repel"][n][0] - 1 > Z_AGREE * m["repel"][n][1]]
    dec = []
    for n in ns:
        vals = m["shrink"].get(n, [])
        if vals and all(
            b[0] + Z_AGREE * np.hypot(a[1], b[1]) < a[0] for a, b in itertools.pairwise(vals)
        ):
            dec.append(n)
    times = ", ".join(str(t) for t in m["jump_times"])
    measured = (
        "the band's mean jump (shortest periodic distance per column) over 0.05 < t/N <= 0.5, "
        "in units of W/4 (its value for independent bands; > 1: repelled): "
        + ", ".join(f"{fmt(*m['repel'][n])} (N = {n})" for n in ns if n in m["repel"])
        + f"; window-averaged mean jump (rows per column) at t/N = {times}: "
        + "; ".join(
            f"N = {n}: " + ", ".join(fmt(*x, 2) for x in vals) for n, vals in m["shrink"].items()
        )
    )
    both = [n for n in ns if n in rep and n in dec]
    verdict = SUPPORTED if len(both) == len(ns) else CANNOT_DECIDE
    detail = (
        "at every N the jump lies above 1 and each value below the one before, by more than "
        "2 combined standard errors"
        if verdict == SUPPORTED
        else f"repelled for {_holds_for(rep)}; shrinking for {_holds_for(dec)}"
    )
    n_show = ns[-2] if len(ns) > 1 else ns[-1]
    shrink = m["shrink"].get(n_show, [])
    short = (
        f"the mean jump over 0.05 < t/N <= 0.5 ranges {_span(m['repel'], ' W/4')} (independent "
        "bands: 1)"
        if m["repel"]
        else ""
    )
    if shrink:
        short += (
            f"; at N = {n_show} the jump falls from {fmt(*shrink[0], 2)} (t/N = "
            f"{m['jump_times'][0]}) to {fmt(*shrink[-1], 2)} rows per column (t/N = "
            f"{m['jump_times'][-1]})"
        )
    return Row(
        "jumps",
        "successive bands are repelled at early times; the band's jumps get smaller as time grows",
        measured,
        Finding(
            "Successive bands repel at early times, and the band's jumps shrink as time grows",
            short or "no band_jump observable",
            verdict,
            detail,
        ),
    )


def row_transition_collapse(m, ns) -> Row:
    ct = _collapse(m, "d/N (window average)", 1)
    sd = m["differences"]["d/N (window average)"][1]
    parts = []
    if sd is not None:
        shrink = [tau for tau, f in zip(sd.taus, sd.per_tau, strict=True) if _shrinks(f)]
        keep = [
            tau
            for tau, f in zip(sd.taus, sd.per_tau, strict=True)
            if f is not None and not _shrinks(f)
        ]
        mixed = [
            tau
            for j, tau in enumerate(sd.taus)
            if not (np.all(sd.diff[:, j] > 0) or np.all(sd.diff[:, j] < 0))
        ]
        if shrink:
            parts.append(f"shrink with N at t/N = {', '.join(f'{x:g}' for x in shrink)}")
        if keep:
            parts.append(f"do not shrink at t/N = {', '.join(f'{x:g}' for x in keep)}")
        if mixed:
            parts.append(f"change sign at t/N = {', '.join(f'{x:g}' for x in mixed)}")
    diffs = ("the differences between successive sizes " + ", ".join(parts)) if parts else ""
    if ct.verdict == COLLAPSES:
        verdict, detail = SUPPORTED, "the curves collapse within errors"
    elif ct.verdict == DOES_NOT_COLLAPSE:
        verdict = NOT_SUPPORTED
        detail = f"not at these sizes; {diffs}" if diffs else "not at these sizes"
    else:
        verdict, detail = CANNOT_DECIDE, diffs or "the null leaves it open"
    measured = f"window-averaged d/N against t/N at {_range(ns)}: " + "; ".join(
        f"{a} < t/N <= {b}: {c.describe()}" for a, b, c in m["collapse"]["d/N (window average)"]
    )
    return Row(
        "transition",
        "a transition regime up to t_c2 with good data collapse, where d and 0.5 - rho_SB fall off",
        measured,
        Finding(
            "In the transition regime (1 < t/N <= 20) d/N is one function of t/N",
            f"{_null_text(ct)} at {_range(ns)}",
            verdict,
            detail,
        ),
    )


def row_tc2(m, ns) -> Row:
    fits = m["scan_fits"]
    zs, const_ok, texts = [], [], []
    for level in TC2_LEVELS:
        power, const = fits[level]
        texts.append(
            f"d/N = {level:g}: t/N ~ N^z with {fit_text(power, 'z')}; constant in N: "
            + ("n/a" if const is None else ("rejected" if const.rejected else "accepted"))
        )
        if power is not None and not power.rejected:
            zs.append((level, power.value("z"), power.error("z")))
        if const is not None:
            const_ok.append(not const.rejected)
    j03 = min(range(len(TC2_LEVELS)), key=lambda j: abs(TC2_LEVELS[j] - 0.03))
    vals = [v for n in ns if np.isfinite(v := m["scan"][n][j03].value)]
    near20 = (
        f"{min(vals):.3g}-{max(vals):.3g} N at d/N = {TC2_LEVELS[j03]:g}"
        if vals
        else f"not reached at d/N = {TC2_LEVELS[j03]:g}"
    )
    measured = (
        "threshold scan of the window-averaged d/N (t/N where it first falls to each level, "
        "stat +- syst; tables below): " + "; ".join(texts) + f"; the paper's ~20 N is {near20}"
    )
    signif = [(lv, z, e) for lv, z, e in zs if abs(z) > Z_AGREE * e]
    complete = len(zs) == len(const_ok) == len(TC2_LEVELS)
    if not complete:
        verdict = CANNOT_DECIDE
        detail = "too few sizes, crossings or accepted fits for every threshold"
    elif all(const_ok):
        verdict, detail = SUPPORTED, "t/N is constant in N at every threshold"
    elif len(signif) == len(zs) and (all(z > 0 for _, z, _ in zs) or all(z < 0 for _, z, _ in zs)):
        verdict = NOT_SUPPORTED
        detail = "t/N drifts with N in one direction at every threshold"
    else:
        verdict = CANNOT_DECIDE
        detail = (
            "the exponent depends on the threshold, which the paper does not state; a "
            "threshold-free end of the regime, or sizes beyond "
            f"{ns[-1]} at which the thresholds' exponents converge, would decide"
        )
    short = (
        (
            "t/N where d/N falls to "
            + ", ".join(f"{lv:g}" for lv, *_ in zs)
            + " scales as "
            + ", ".join(f"N^({z:.2g} +- {e:.2g})" for _, z, e in zs)
        )
        if zs
        else "no accepted power law of t/N in N at any threshold"
    ) + f" over {_range(ns)}"
    if const_ok:
        short += (
            f" (constant in N rejected at {sum(not c for c in const_ok)} of {len(const_ok)} "
            f"thresholds; {near20})"
        )
    return Row(
        "tc2",
        "the transition regime ends at t_c2 ~ 20 N",
        measured,
        Finding("The transition regime ends at a t_c2 proportional to N", short, verdict, detail),
    )


def row_attract(m, ns) -> Row:
    fit = m["attract_fit"]
    cr = m["attract"]
    measured = (
        "t/N where the window-averaged 0.5 - rho_SB first reaches 0 (stat +- syst): "
        + ", ".join(f"{_cross(cr[n])} (N = {n})" for n in ns)
        + f"; against N: {fit_text(fit, 'z')} (stat and syst in quadrature)"
    )
    n = ns[-1]
    last_tc2 = m["scan"][n][-1]
    later = z_score((cr[n].value, cr[n].total), (last_tc2.value, last_tc2.total))
    if fit is None or fit.rejected or any(not np.isfinite(c.value) for c in cr.values()):
        verdict, detail = CANNOT_DECIDE, "the crossing is missing or its form is rejected"
    elif abs(fit.value("z")) <= Z_AGREE * fit.error("z"):
        verdict, detail = SUPPORTED, "its t/N does not depend on N within errors"
    else:
        verdict = NOT_SUPPORTED
        detail = (
            f"it reaches 0 at every N, but t/N grows with N; at N = {n} it lies "
            f"{later:.1f} combined errors after t_c2 at d/N = {TC2_LEVELS[-1]:g}"
        )
    short = f"0.5 - rho_SB first reaches 0 at t/N = {_cross_ends(cr)}"
    if fit is not None and not fit.rejected:
        short += f", growing as {_z_of(fit)} ({fit.brief()})"
    return Row(
        "attract",
        "by the end of the transition regime the interaction turns attractive",
        measured,
        Finding(
            "The interaction turns attractive (0.5 - rho_SB reaches 0) at a fixed multiple of "
            "N, by the end of the transition regime",
            short,
            verdict,
            detail,
        ),
    )


def row_canyon(m) -> Row | None:
    pts = m["canyon"]
    if not pts:
        return None
    n = m["snaps_n"]

    def at(p):
        return f"{p.t / n:.0f} N"

    measured = (
        f"at N = {n}, mean density {NEAR[0]}-{NEAR[1]} rows from the band / >= {FAR} rows away, "
        "and the excess against its shuffled-field null (tables below): "
        + "; ".join(
            f"t = {at(p)}: {fmt(*p.near)} / {fmt(*p.far)}"
            + (
                f", excess {fmt(p.null.excess, p.null.excess_err)} against "
                f"{fmt(p.null.null, p.null.null_err)} (z = {p.null.z:.1f})"
                if p.null
                else ""
            )
            for p in pts
        )
    )
    later = pts[1:] or pts
    if all(p.null is None for p in pts):
        verdict, detail = CANNOT_DECIDE, "no shuffled-field null (bond disorder)"
    elif all(p.above for p in later):
        verdict = SUPPORTED
        first = pts[0].null
        detail = f"above the null at every time after t = {at(pts[0])}"
        if len(pts) > 1 and first is not None:
            detail += (
                f"; at t = {at(pts[0])} the excess is {first.ratio:.3g} times the null "
                f"(z = {first.z:.1f}): {100 / first.ratio:.0f} % of it is what a minimal path "
                "selects in a field without structure"
            )
        detail += f"; {pts[0].fields} fields a time, {SHUFFLES} shuffles of each"
    elif not any(p.above for p in pts):
        verdict, detail = NOT_SUPPORTED, "the excess is within 2 errors of the null at every time"
    else:
        verdict = CANNOT_DECIDE
        detail = "above the null at t = " + ", ".join(at(p) for p in pts if p.above) + " only"
    ratios = [p for p in later if p.null is not None]
    span = sorted({f"{p.null.ratio:.3g}" for p in ratios}, key=float)
    short = (
        f"the density excess next to the band is {'-'.join(dict.fromkeys([span[0], span[-1]]))} "
        f"times its shuffled-field null from t = {at(later[0])} on "
        f"(z >= {min(p.null.z for p in ratios):.1f})"
        if ratios
        else "no null"
    )
    if len(pts) > 1 and pts[0].null is not None:
        f0 = pts[0].null
        short += (
            f", {f0.ratio:.3g} times it at t = {at(pts[0])} ({fmt(f0.excess, f0.excess_err)} "
            f"against {fmt(f0.null, f0.null_err)})"
        )
    return Row(
        "canyon",
        "Fig. 4: homogeneous at t ~ 4N, then dense regions, the band trapped in a canyon of "
        "high density",
        measured,
        Finding(
            "The band lies in a canyon of high density beyond what a minimal path selects by "
            "itself",
            short,
            verdict,
            detail,
        ),
    )


def _z_list(rows) -> str:
    return ", ".join(f"{z:+.1f}" for *_, z, _rel in rows)


def row_variants(m) -> Row | None:
    if not m["variants"]:
        return None
    rows = [r for r in variant_comparison(m) if np.isfinite(r[5])]
    if not rows:
        return None
    sb = [r for r in rows if r[0][0].split()[0] == r[0][1].split()[0]]
    st = [r for r in rows if r[0][0].split()[0] != r[0][1].split()[0]]
    agree_sb = [r for r in sb if abs(r[5]) <= Z_AGREE]
    almost = [r for r in sb if abs(r[5]) <= Z_AGREE or abs(r[6]) < ALMOST]
    off = [r for r in sb if abs(r[5]) > Z_AGREE]
    dz = [r for r in st if r[1] in ("d", "excess")]
    agree_st = [r for r in dz if abs(r[5]) <= Z_AGREE]
    deficit = [r for r in st if r[1] == "deficit"]
    higher = [100 * -r[6] / (1 + r[6]) for r in deficit]
    sb_text = "; ".join(
        f"{a} / {b}, {QUANTITIES[q]} at {sw} sweeps: {fmt(*x)} / {fmt(*y)} (z = {z:+.1f})"
        for (a, b), q, sw, x, y, z, _ in sb
        if q == "deficit"
    )
    measured = (
        f"at N = {m['n_var']}, against sweeps: {sb_text}; of the {len(sb)} site/bond "
        f"comparisons (1 - <rho>, d/N, 0.5 - rho_SB at {SWEEPS[0]} and {SWEEPS[1]} sweeps), "
        f"{len(agree_sb)} agree within errors"
        + (
            "; the others: "
            + "; ".join(
                f"{a.split()[0]} lattice, {QUANTITIES[q]} at {sw} sweeps ({100 * rel:+.1f} %, "
                f"z = {z:+.1f})"
                for (a, b), q, sw, x, y, z, rel in off
            )
            if off
            else ""
        )
        + (
            f". Square against tilted (variants.png: the same shapes): d/N and 0.5 - rho_SB "
            f"{len(agree_st)} of {len(dz)} comparisons within errors (z = {_z_list(dz)}); "
            f"1 - <rho> higher on the tilted lattice by "
            + ", ".join(f"{h:.0f} %" for h in higher)
            + f" (z = {_z_list(deficit)})"
            if st
            else ""
        )
    )
    verdict = SUPPORTED if sb and len(almost) == len(sb) else NOT_SUPPORTED
    detail = (
        f"site/bond: every comparison within 2 combined errors or {100 * ALMOST:.0f} % (the "
        "reading of 'essentially')"
        if verdict == SUPPORTED
        else f"site/bond: {len(sb) - len(almost)} comparisons beyond 2 errors and "
        f"{100 * ALMOST:.0f} %"
    )
    if higher:
        detail += (
            f"; square and tilted agree in shape, not in value ({min(higher):.0f}-"
            f"{max(higher):.0f} % in 1 - <rho>)"
        )
    largest = max(sb, key=lambda r: abs(r[5])) if sb else None
    short = f"{len(agree_sb)} of {len(sb)} site/bond comparisons agree within errors against sweeps"
    if largest is not None and abs(largest[5]) > Z_AGREE:
        (a, _b), q, sw, _x, _y, z, rel = largest
        short += (
            f" (the other: {a.split()[0]} {QUANTITIES[q]} at {sw} sweeps, {100 * rel:+.1f} %, "
            f"z = {z:+.1f})"
        )
    return Row(
        "variants",
        "site and bond versions give essentially the same results; the square lattice (first "
        "and second neighbours) and the tilted one (nearest neighbours) agree qualitatively",
        measured,
        Finding(
            "Site and bond disorder give essentially the same results, square and tilted "
            "lattices qualitatively the same",
            short,
            verdict,
            detail,
        ),
    )


def claim_rows(m) -> list[Row]:
    """Every claim's row, in the order of the tables; each row's finding is one line of
    the findings block."""
    ns = list(m["samples"])
    rows = [
        row_early_collapse(m, ns),
        row_late(m, ns),
        row_first(m, ns),
        row_tc1(m, ns),
        row_jumps(m, ns),
        row_transition_collapse(m, ns),
        row_tc2(m, ns),
        row_attract(m, ns),
        row_canyon(m),
        row_variants(m),
    ]
    return [r for r in rows if r is not None]


ERRORS = (
    "Errors are one standard error over samples (sizes are independent runs). Crossing "
    f"times: value +- stat +- syst, stat from a bootstrap over samples ({N_BOOT} resamples, "
    f"seed {SEED}), syst half the range of three interpolations (linear, PCHIP, cubic "
    "spline, in ln t and ln y; in ln t and y for 0.5 - rho_SB); fits of crossing times "
    "against N use stat and syst added in quadrature. Every fit gives chi2/dof and its "
    "p-value; a form with p < 0.003 or "
    "chi2/dof > 2 is rejected and its parameters carry no error; accepted "
    "ones carry the Birge-scaled error. Collapse verdicts (`jaxshear.analysis.collapse_test`) "
    "compare the Houdayer-Hartmann quality S of the sizes' curves (ln y against ln t/N) with "
    f"its split-half null ({SPLITS} random halvings of each curve's samples, seed {SEED}): "
    "collapses within the null's 95 % point, does not collapse beyond its 99.7 %, cannot be "
    f"decided between. Two values agree if they differ by at most {Z_AGREE:g} combined "
    "standard errors."
)


def table(rows) -> list[str]:
    lines = ["| claim (paper) | measured | verdict |", "|---|---|---|"]
    lines += [f"| {r.paper} | {r.measured} | {r.verdict_cell()} |" for r in rows]
    return lines


def claims(m, rows, timings) -> str:
    ns = list(m["samples"])
    samples = ", ".join(f"{k} (N={n})" for n, k in m["samples"].items())
    lines = ["# PRL 84, 3851: each claim next to what jaxshear measured", ""]
    lines.append(
        "Machine-written by `experiments/paper/make_figures.py` from the files in "
        "`experiments/paper/results/` (a test fails when it is out of date). Square "
        "lattice, site disorder (the primary variant) unless stated. Values at a time between "
        "grid points (t/N = 1, 10, 100, 1000; 10 and 100 sweeps) are each sample's series "
        "interpolated linearly in log t between the two grid points around it "
        "(`jaxshear.analysis.value_at`), then averaged. Every crossing time and every "
        "comparison drawn from d uses its window average (over the steps since the "
        "previous grid point). The findings below are the verdicts of the table after them, "
        "written from the same structures; [README.md](README.md) has the same block."
    )
    lines.append("")
    lines.append(findings_block([r.finding for r in rows]).rstrip("\n"))
    lines += ["", "## Each claim", "", ERRORS, "", f"Samples: {samples}.", ""]
    lines += table(rows)
    lines += ["", "## t_c1: the forms against N", ""]
    lines.append(
        f"t_c1/N (the window-averaged d/N first falls to {TC1_LEVEL:g}; stat +- syst): "
        + ", ".join(f"{_cross(m['tc1'][n])} (N = {n})" for n in ns)
        + ". Local slopes d ln(t_c1/N) / d ln N between successive sizes: "
        + ", ".join(
            f"{np.log(m['tc1'][b].value / m['tc1'][a].value) / np.log(b / a):.2f}"
            for a, b in itertools.pairwise(ns)
        )
        + ". Fits with stat and syst added in quadrature (sizes independent). The limit a "
        f"belongs to the threshold {TC1_LEVEL:g} (another threshold moves it); what the fits "
        "test is the form of the approach, a limit or a growth:"
    )
    lines += ["", f"| form | parameters | chi2/dof | p | verdict | t_c1/N at N = {PREDICT_N} |"]
    lines.append("|---|---|---|---|---|---|")
    for kind, text, _name, _short in TC1_FORMS:
        f = m["tc1_fits"][kind]
        if f is None:
            lines.append(f"| {text} | too few sizes | | | | |")
            continue
        if f.rejected:
            pars = ", ".join(f"{k} = {v:.3g}" for k, v in zip(f.names, f.params, strict=True))
            pars += " (no errors)"
        else:
            pars = ", ".join(
                f"{k} = {fmt(v, f.error(k))}" for k, v in zip(f.names, f.params, strict=True)
            )
        lines.append(
            f"| {text} | {pars} | {f.chi2_dof:.3g} ({f.dof} dof) | {f.p_value:.2g} | "
            f"{'rejected' if f.rejected else 'accepted'} | "
            f"{'' if f.rejected else f'{predict(kind, f, PREDICT_N):.3g}'} |"
        )
    lines += ["", "## t_c2: the threshold scan", ""]
    lines.append(
        "t/N where the window-averaged d/N first falls to each threshold (stat +- syst), its "
        "power law in N (t/N ~ N^z) and the test that it is constant in N:"
    )
    lines += ["", "| d/N | " + " | ".join(f"N = {n}" for n in ns) + " | t/N ~ N^z | constant |"]
    lines.append("|---" * (len(ns) + 3) + "|")
    for j, level in enumerate(TC2_LEVELS):
        power, const = m["scan_fits"][level]
        lines.append(
            f"| {level:g} | "
            + " | ".join(_cross(m["scan"][n][j]) for n in ns)
            + f" | {fit_text(power, 'z')} | "
            + (
                "n/a"
                if const is None
                else f"{'rejected' if const.rejected else 'accepted'}: {const.brief()}"
            )
            + " |"
        )
    lines += ["", "## Collapse tests", ""]
    lines.append(
        "S of the sizes' curves against the split-half null (the spread of S between two "
        "random halves of the same samples):"
    )
    lines += ["", "| observable | t/N | S | points | null 95 % | null 99.7 % | verdict |"]
    lines.append("|---|---|---|---|---|---|---|")
    for label, crows in m["collapse"].items():
        for a, b, ct in crows:
            lines.append(
                f"| {label} | {a}..{b} | {ct.s:.3g} | {ct.points} | {ct.q95:.3g} | "
                f"{ct.q997:.3g} | {ct.verdict} |"
            )
    lines += ["", "## Differences between successive sizes", ""]
    lines.append(
        "ln y(N') - ln y(N) for successive sizes N < N' at fixed t/N (error: the samples' "
        "covariance, sizes independent), the power law |difference| ~ N^z at each t/N (none "
        "where the sign changes) and the joint fit (one z, one amplitude per t/N, full "
        "covariance) over the t/N of one sign. A collapse with O(1/N) corrections has "
        "z = -1."
    )
    for label, groups in m["differences"].items():
        for sd in groups:
            if sd is None:
                continue
            lines += ["", f"{label}:", ""]
            lines.append(
                "| t/N | " + " | ".join(f"{a} -> {b}" for a, b in sd.pairs) + " | |diff| ~ N^z |"
            )
            lines.append("|---" * (len(sd.pairs) + 2) + "|")
            for j, tau in enumerate(sd.taus):
                lines.append(
                    f"| {tau:g} | "
                    + " | ".join(fmt(sd.diff[i, j], sd.err[i, j], 2) for i in range(len(sd.pairs)))
                    + f" | {fit_text(sd.per_tau[j], 'z') if sd.per_tau[j] else 'sign changes'} |"
                )
            if sd.joint is not None:
                lines += [
                    "",
                    f"Joint fit over t/N = {', '.join(f'{x:g}' for x in sd.joint_taus)}: "
                    f"{fit_text(sd.joint, 'z')} ({sd.joint.errors_used}).",
                ]
    lines += ["", "## The interaction turns attractive", ""]
    lines.append(
        "t/N where the window-averaged 0.5 - rho_SB first reaches 0 (stat +- syst): "
        + ", ".join(f"{_cross(m['attract'][n])} (N = {n})" for n in ns)
        + f"; against N: {fit_text(m['attract_fit'], 'z')}."
    )
    if m["variants"]:
        lines += ["", "## Variants", ""]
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
        lines += ["", "## The canyon against its shuffled-field null", ""]
        lines.append(
            f"N = {m['snaps_n']}, the snapshot fields: mean density at row distance "
            f"{NEAR[0]}-{NEAR[1]} from the band and at >= {FAR} (mean and error over the "
            "fields), their difference (the excess), and the same excess in shuffled copies of "
            f"each field ({SHUFFLES} random permutations of its values, each with its own "
            "minimal path: what a minimal path selects in a field without structure; error "
            "over fields and shuffles):"
        )
        lines += ["", "| t | fields | near | far | excess | null | excess / null | z | verdict |"]
        lines.append("|---|---|---|---|---|---|---|---|---|")
        for p in m["canyon"]:
            nl = p.null
            cells = (
                [
                    fmt(nl.excess, nl.excess_err),
                    fmt(nl.null, nl.null_err),
                    f"{nl.ratio:.3g}",
                    f"{nl.z:.1f}",
                    SUPPORTED + " (above the null)" if p.above else NOT_SUPPORTED,
                ]
                if nl is not None
                else ["n/a"] * 4 + [CANNOT_DECIDE]
            )
            lines.append(
                f"| {p.t / m['snaps_n']:.0f} N | {p.fields} | {fmt(*p.near)} | {fmt(*p.far)} | "
                + " | ".join(cells)
                + " |"
            )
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


def readme(m, rows, scenes, timings, rerun) -> str:
    """docs/paper/README.md: the findings, the runs, the readings, the figures and the
    claims table."""
    lines = [
        "# Reproducing PRL 84, 3851 (Török, Krishnamurthy, Kertész, Roux, 2000)",
        "",
        "Machine-written by `experiments/paper/make_figures.py` from the files in "
        "`experiments/paper/results/` (and the rerun's [wall-time.json](wall-time.json)); "
        "a test fails when it is out of date. Runs: `python experiments/paper/run_all.py` "
        "(the scene files in `experiments/paper/`, results in `experiments/paper/results/`, "
        "resumable per size; `--smoke` in seconds, which the tests run), then `python "
        "experiments/paper/make_figures.py` (this folder's figures, this page and "
        "[claims.md](claims.md), the full tables of numbers with their errors). Exact 20-bit "
        "arithmetic, densities uniform on [0, 1).",
        "",
        findings_block([r.finding for r in rows]).rstrip("\n"),
        "",
        "Each finding is the verdict of a row of the table below (and of claims.md, which "
        "has the fits, the threshold scan, the collapse tests and the null behind it).",
        "",
        "## Runs",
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
        f"- t_c1 and t_c2 are defined by thresholds the paper does not give: t_c1 where d/N "
        f"first falls to {TC1_LEVEL:g}; t_c2 is scanned over d/N = "
        + ", ".join(f"{lv:g}" for lv in TC2_LEVELS)
        + ", since its N-dependence changes with the threshold.",
        "- A snapshot at t is the field after t refreshes (Fig. 4: t = 10^3 .. 10^6 at "
        "N = 256), greyscale with low density dark, as the paper's text reads (\"black lines "
        'surrounded by white"). The canyon is measured against a null: the same field '
        "values shuffled, with their own minimal path.",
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
        ERRORS + " The tables behind each number are in [claims.md](claims.md).",
        "",
    ]
    lines += table(rows)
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
    points = canyon(profiles, snaps[1]) if snaps is not None else []
    m = measure(results, loaded, points, snaps_n, n_var)
    rows = claim_rows(m)
    scenes = {"fig2_fig3": main_run, **({"fig4": snaps} if snaps else {}), **loaded}
    (args.docs / "claims.md").write_text(claims(m, rows, timings))
    (args.docs / "README.md").write_text(readme(m, rows, scenes, timings, rerun))
    print(f"wrote {'' if args.no_figures else 'figures, '}README.md and claims.md in {args.docs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
