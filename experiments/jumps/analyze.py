"""What makes the band jump (issue 28, study 4), by the plan of docs/plans.md (section 4):
P(jump | wall density) from the exact joint counts of every step (``wall_jumps``),
whether it is one curve across N where P(jump | <rho>) is not, whether it rises as the
wall weakens, and whether the wall of the previous band predicts the jump.

python experiments/jumps/analyze.py               # docs/jumps/README.md
python experiments/jumps/analyze.py --results DIR --docs DIR

Every number on the page is computed here from ``results/walls.nc``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import jaxshear
from jaxshear import analysis as A
from jaxshear.analysis.report import CANNOT_DECIDE, NOT_SUPPORTED, SUPPORTED

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
import scenes  # noqa: E402  (the shared helpers of the experiments)
from scenes import timings_line  # noqa: E402

SPLITS = 200
SEED = 28
MIN_JUMPS = 20  # a bin enters the comparison across N with at least this many jumps per N
DECILE = 0.1  # the weakest and densest walls: the bins holding the outer 10 % of steps
SIG = 3.0


def load(results: Path):
    path = results / "walls.nc"
    ds = jaxshear.open_result(path)
    if ds.attrs.get("partial"):
        raise SystemExit(f"{path} is a partial result: finish run_all.py first")
    return ds


def counts(ds, n, wall_of="previous_band", offset=1, side="weaker", since=None):
    """Per sample (samples, bins, jump) the exact counts of the steps 1..steps-1 (or from
    the grid point ``since`` * N on: the difference of two cumulative records)."""
    one = ds.sel(size=n)
    m = int(one["n_samples"])
    sel = one["wall_jumps_per_sample"].sel(wall_of=wall_of, offset=offset, side=side)
    t = one["t"].values
    last = int(np.flatnonzero(t >= 0)[-1])
    c = sel.values[:m, last]
    if since is not None:
        k = int(np.searchsorted(t[: last + 1], since * n))
        c = c - sel.values[:m, k]
    return np.rint(c).astype(np.int64)


def ratio_curve(c):
    """P(jump | bin) pooled over samples, with the ratio estimator's standard error over
    samples (the steps of one sample are correlated; the samples are independent)."""
    jumps, total = c[..., 1].astype(float), c.sum(-1).astype(float)
    m = c.shape[0]
    J, T = jumps.sum(0), total.sum(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = J / T
        resid = jumps - p * total
        var = m / (m - 1) * np.sum(resid**2, 0) / T**2 if m > 1 else np.full_like(p, np.nan)
    return p, np.sqrt(var), J, T


def bin_centres(ds):
    edges = np.asarray(ds["wall_bin"].values, float)
    return edges + 0.5 * (edges[1] - edges[0])


def collapse_of_walls(ds, sizes, common):
    """The calibrated collapse of ln P(jump | w) across N on the common bins."""
    x = bin_centres(ds)[common]

    def curve_of(xx, ps):
        half = ps.reshape(ps.shape[0], -1, 2)
        p, e, _, _ = ratio_curve(half)
        with np.errstate(divide="ignore", invalid="ignore"):
            return xx, np.log(p), e / p

    curves = [(x, counts(ds, n)[:, common].reshape(-1, 2 * common.sum())) for n in sizes]
    return A.collapse_test(curves, curve_of, splits=SPLITS, seed=SEED)


def collapse_of_density(ds, sizes):
    """The same test for the jump rate against <rho> (window averages against <rho> at
    the window's end, t >= 10 N): per sample columns [<rho>..., rate...]."""
    curves = []
    for n in sizes:
        one = ds.sel(size=n)
        m = int(one["n_samples"])
        t = one["t"].values
        keep = np.flatnonzero(t >= 10 * n)
        rho = one["mean_density_per_sample"].values[:m][:, keep]
        rate = one["jump_rate_window_per_sample"].values[:m][:, keep]
        curves.append((keep, np.concatenate([rho, rate], axis=1)))

    def curve_of(_x, ps):
        k = ps.shape[1] // 2
        rho, rate = ps[:, :k], ps[:, k:]
        m_rate, e_rate = A.mean_sem(rate)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.nanmean(rho, 0), np.log(m_rate), e_rate / m_rate

    return A.collapse_test(curves, curve_of, splits=SPLITS, seed=SEED)


def spreads(ds, sizes, common, per_n):
    """The largest ratio between the sizes' P(jump | w) over the common bins, and between
    their jump rates at the same <rho> (each size's mean jump rate against its mean <rho>
    at t >= 10 N, interpolated in ln P at 25 <rho> over the range they share): how far
    each law is from one curve, in factors (not in the plan: a description)."""
    p = np.array([per_n[n][0][common] for n in sizes])
    w = float(np.max(p.max(0) / p.min(0)))
    curves = []
    for n in sizes:
        one = ds.sel(size=n)
        m = int(one["n_samples"])
        keep = np.flatnonzero(one["t"].values >= 10 * n)
        rho = np.nanmean(one["mean_density_per_sample"].values[:m][:, keep], 0)
        rate = np.nanmean(one["jump_rate_window_per_sample"].values[:m][:, keep], 0)
        ok = rate > 0
        order = np.argsort(rho[ok])
        curves.append((rho[ok][order], np.log(rate[ok][order])))
    lo = max(c[0][0] for c in curves)
    hi = min(c[0][-1] for c in curves)
    if not lo < hi:
        return w, float("nan")
    grid = np.linspace(lo, hi, 25)
    lr = np.array([np.interp(grid, x, y) for x, y in curves])
    return w, float(np.exp(np.max(lr.max(0) - lr.min(0))))


def slope(ds, sizes, common):
    """ln P(jump | w) against w, pooled over N (weighted least squares on the common
    bins)."""
    per = np.concatenate([counts(ds, n)[:, common] for n in sizes])
    p, e, _, _ = ratio_curve(per)
    x = bin_centres(ds)[common]
    ok = (p > 0) & np.isfinite(e) & (e > 0)
    design = np.column_stack([np.ones(ok.sum()), x[ok]])
    return A.fit_linear(design, np.log(p[ok]), e[ok] / p[ok], ("ln_a", "b"), "ln P = a + b w")


def deciles(ds, sizes, wall_of):
    """P(jump) in the lowest bins holding at most a tenth of the steps' walls and in the
    highest bins from the last tenth on (the top bin where it alone holds more),
    pooled over N, their ratio and its bootstrap-free error (ratio estimators)."""
    per = np.concatenate([counts(ds, n, wall_of=wall_of) for n in sizes])
    total = per.sum((0, 2))
    cum = np.cumsum(total) / total.sum()
    low = np.flatnonzero(cum <= DECILE)
    low = low if low.size else np.array([0])
    before = cum - total / total.sum()  # the steps in the bins below each bin
    high = np.flatnonzero(before >= 1 - DECILE)
    high = high if high.size else np.array([total.size - 1])
    held = (float(cum[low[-1]]), float(1 - before[high[0]]))
    out = []
    for idx in (low, high):
        grouped = per[:, idx].sum(1, keepdims=True)
        p, e, _, _ = ratio_curve(grouped)
        out.append((float(p[0]), float(e[0])))
    (pl, el), (ph, eh) = out
    if not (pl > 0 and ph > 0):
        return pl, el, ph, eh, float("nan"), float("nan"), held
    r = pl / ph
    return pl, el, ph, eh, r, r * np.hypot(el / pl, eh / ph), held


def analyse(ds):
    sizes = [int(n) for n in ds["size"].values]
    per_n = {n: ratio_curve(counts(ds, n)) for n in sizes}
    common = np.all([per_n[n][2] >= MIN_JUMPS for n in sizes], axis=0)
    r = {"sizes": sizes, "per_n": per_n, "common": common}
    if common.sum() >= 2:
        r["walls"] = collapse_of_walls(ds, sizes, common)
        r["slope"] = slope(ds, sizes, common)
        chi2, dof = 0.0, 0
        for b in np.flatnonzero(common):
            vals = np.array([per_n[n][0][b] for n in sizes])
            errs = np.array([per_n[n][1][b] for n in sizes])
            if not np.all(errs > 0):
                continue  # (no scatter between samples: no error to compare with)
            f = A.constancy_test(vals, errs)
            chi2, dof = chi2 + f.chi2, dof + f.dof
        r["chi2"] = (chi2, dof, A.p_value(chi2, dof))
        r["spreads"] = spreads(ds, sizes, common, per_n)
    r["density"] = collapse_of_density(ds, sizes)
    r["predict"] = deciles(ds, sizes, "previous_band")
    r["landed"] = deciles(ds, sizes, "band")
    return r


def findings(r):
    F = []
    sizes = ", ".join(map(str, r["sizes"]))
    if "walls" not in r:
        F.append(A.Finding("P(jump | w) across N", "fewer than two common bins", CANNOT_DECIDE))
        return F
    w, d, s = r["walls"], r["density"], r["slope"]
    chi2, dof, p = r["chi2"]
    rises = (not s.rejected) and s.value("b") + SIG * s.error("b") < 0
    if w.verdict == A.COLLAPSES and d.verdict == A.DOES_NOT_COLLAPSE and rises:
        verdict = SUPPORTED
    elif w.verdict == A.DOES_NOT_COLLAPSE or (not s.rejected and s.value("b") > 0):
        verdict = NOT_SUPPORTED
    else:
        verdict = CANNOT_DECIDE
    F.append(
        A.Finding(
            "The band jumps when its weaker wall (offset 1, the wall of B_(t-1)) is weak, "
            f"one law P(jump | w) at N = {sizes} where P(jump | <rho>) is not",
            f"P(jump | w): {w.describe()}; bins compared one by one: chi2/dof = "
            f"{chi2 / dof:.3g} ({A.p_text(p)}, {dof} dof); P(jump | <rho>): {d.describe()}; "
            f"ln P against w: {s.describe('b')}",
            verdict,
            f"{int(r['common'].sum())} bins with at least {MIN_JUMPS} jumps at every N; not "
            f"in the plan, as a description: the sizes' P(jump | w) differ by at most a factor "
            f"{r['spreads'][0]:.3g} over these bins, their P(jump | <rho>) by up to a factor "
            f"{r['spreads'][1]:.3g} at the same <rho> (t >= 10 N)",
        )
    )
    pl, el, ph, eh, ratio, err, held = r["predict"]
    verdict = SUPPORTED if np.isfinite(err) and abs(ratio - 1) >= SIG * err else CANNOT_DECIDE
    F.append(
        A.Finding(
            "The wall of the previous band predicts the jump",
            f"P(jump) = {A.fmt(pl, el)} in the weakest walls of B_(t-1) against "
            f"{A.fmt(ph, eh)} in the densest: ratio {A.fmt(ratio, err)}",
            verdict,
            f"statistical errors over samples; whole bins of width 1/32: the weakest are "
            f"the lowest bins holding at most a tenth of the steps ({held[0]:.1%}), the "
            f"densest the highest bins starting in the last tenth, or the top bin alone "
            f"({held[1]:.1%} of the steps: the bins cannot split the dense walls finer)",
        )
    )
    return F


def write_page(r, ds, docs: Path, results: Path) -> Path:
    lines = [
        "# What makes the band jump: the walls",
        "",
        "Written by `experiments/jumps/analyze.py` from `experiments/jumps/results/walls.nc` "
        "by the plan committed before the runs ([docs/plans.md](../plans.md), section 4). "
        "Do not edit by hand.",
        "",
        A.findings_block(findings(r)),
        "",
        "## P(jump | w) per N (offset 1, weaker side, the wall of B_(t-1); every step)",
        "",
        "| w (bin centre) | " + " | ".join(f"N = {n}" for n in r["sizes"]) + " |",
        "|---|" + "---|" * len(r["sizes"]),
    ]
    x = bin_centres(ds)
    for b in range(x.size):
        if not any(r["per_n"][n][3][b] > 0 for n in r["sizes"]):
            continue
        cells = []
        for n in r["sizes"]:
            p, e, J, T = (v[b] for v in r["per_n"][n])
            cells.append(f"{A.fmt(p, e)} ({int(J)}/{int(T)})" if T > 0 else "")
        lines.append(f"| {x[b]:.4g} | " + " | ".join(cells) + " |")
    lines += ["", timings_line(results, ("walls",))]
    return scenes.write_page(docs, "README.md", lines)


def main(argv=None) -> int:
    def make(results, docs):
        ds = load(results)
        return write_page(analyse(ds), ds, docs, results)

    return scenes.page_main(__doc__, HERE / "results", ROOT / "docs" / "jumps", make, argv)


if __name__ == "__main__":
    sys.exit(main())
