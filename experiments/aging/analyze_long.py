"""Aging at long waiting times (issue 28, study 2), by the plan of docs/plans.md
(section 2): mu(t_w) in sliding windows of three waiting times with the calibrated
collapse, whether it settles (at 1: simple aging) or drifts; the local exponent of
1 - <rho> against t and N; whether 1 - <rho> is heading to 0.

python experiments/aging/analyze_long.py           # docs/aging/long.md
python experiments/aging/analyze_long.py --results DIR --docs DIR

Reads ``results/aging_long.nc`` (N = 64, 128), ``results/aging_long_N256.nc`` where it
is there, and the committed ``results/aging_square_site.nc`` (N = 32..512 to 4000 N) for
the local exponents; every number on the page is computed here.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
import analyze as short  # noqa: E402  (the mu estimator and collapse tests of the aging page)
import scenes  # noqa: E402  (the shared helpers of the experiments)
from scenes import timings_line  # noqa: E402

from jaxshear import analysis as A  # noqa: E402
from jaxshear.analysis.report import CANNOT_DECIDE, NOT_SUPPORTED, SUPPORTED  # noqa: E402

ROOT = HERE.parent.parent
SEED = 28
AGREE, DRIFT = 2.0, 3.0
DRIFT_FROM = 100.0  # "keeps drifting": one mu rejected over the windows at t_w >= this N
SLOPE_WIDTH, SLOPE_STEP = 9, 8  # local exponents over half a decade (16 points per decade)
# two sizes' windows are the same t/N within half a grid spacing: each size's windows
# start at its first grid point at or after 10 N, and these lie up to a spacing apart
MATCH = 0.5 * np.log(10) / 16
FIT_FROM = 100.0  # the fits of 1 - <rho>(t) use t >= this many N ...
FIT_POINTS_PER_DECADE = 4  # ... at this many points per decade (a well-conditioned covariance)
N_CALIBRATE = 200  # bootstrap curves that calibrate a fit's p-value


def lattices(results: Path):
    out = []
    for name in ("aging_long", "aging_long_N256"):
        path = results / f"{name}.nc"
        if path.exists():
            lat = short.Lattice(name, path)
            if lat.ds.attrs.get("partial"):
                raise SystemExit(f"{path} is a partial result: finish run_all.py first")
            out.append(lat)
    if not out:
        raise SystemExit(f"{results}: no aging_long result: run run_all.py first")
    return out


def mu_study(lat, n):
    """mu(t_w) in windows of three successive waiting times (all of them: t_w >= 10 N),
    each window's range of mu that collapses against its own split-half null."""
    r, tw = lat.runs[n], lat.tw[n]
    per = r.values["band_overlap"]
    idx = list(range(len(tw)))
    windows = short.mu_windows(r, tw, n, idx, per, SEED)
    ranges = []
    for k in range(len(idx) - short.MU_WINDOW + 1):
        sub = idx[k : k + short.MU_WINDOW]
        curves = short.two_time_curves(r, tw, sub, per)
        null = A.pooled_null(short.curve_nulls(curves, SEED + k))
        ranges.append(short.aging_test(curves, null))
    return windows, ranges


def settles(windows):
    """The plan's rule: the last three windows share one mu and their slope in ln t_w is
    within AGREE errors of 0 (settles); one mu rejected over the windows at t_w >= 100 N
    (keeps drifting)."""
    w = windows.windows
    mus = np.array([m for _, m, _ in w])
    errs = np.array([e for _, _, e in w])
    centre = np.array([math.exp(np.mean(np.log(tws))) for tws, _, _ in w])
    cov = windows.cov  # the windows share samples and waiting times
    last = np.arange(len(w) - 3, len(w))
    sub = cov[np.ix_(last, last)]
    const_last = A.constancy_test(mus[last], sub)
    x = np.log(centre[last])
    slope = A.fit_linear(
        np.column_stack([np.ones(3), x - x.mean()]), mus[last], sub, ("c", "b"), "line"
    )
    late = np.flatnonzero([min(tws) >= DRIFT_FROM for tws, _, _ in w])
    const_late = A.constancy_test(mus[late], cov[np.ix_(late, late)]) if late.size >= 2 else None
    b, eb = slope.params[1], slope.plain_errors[1] * max(slope.birge, 1.0)
    settled = (not const_last.rejected) and abs(b) <= AGREE * eb
    drifting = const_late is not None and const_late.rejected
    return settled, drifting, const_last, (b, eb), const_late, mus, errs


def local_exponents(lat, n):
    """s = -d ln(1 - <rho>) / d ln t in half-decade windows from t = 10 N (the sign
    flipped from jaxshear.analysis.local_exponents: s > 0 while 1 - <rho> falls)."""
    r = lat.runs[n]
    keep = r.t >= 10 * n
    le = A.local_exponents(
        r.t[keep], 1 - r.values["mean_density"][:, keep], SLOPE_WIDTH, SLOPE_STEP, seed=SEED
    )
    return dataclasses.replace(le, values=-le.values)


def limit_fits(lat, n):
    """1 - <rho>(t) at t >= 100 N (thinned to FIT_POINTS_PER_DECADE per decade) with the
    mean's covariance: a t^-e (limit 0) and c + a t^-e (limit c), each with its
    calibrated p (N_CALIBRATE bootstrap curves of the fitted form plus the data's own
    fluctuations, refitted)."""
    r = lat.runs[n]
    t = r.t.astype(float)
    lt = np.log(t[t > 0])
    targets = np.exp(
        np.arange(np.log(FIT_FROM * n), lt[-1] + 1e-9, np.log(10) / FIT_POINTS_PER_DECADE)
    )
    idx = np.unique([short.grid_index(r.t, x) for x in targets])
    per = 1 - r.values["mean_density"][:, idx]
    tt = t[idx]
    y = A.mean_sem(per)[0]
    cov = A.mean_covariance(per)
    reps = A.resampled_means(per, n_boot=N_CALIBRATE, seed=SEED)

    def zero(yy, c=cov):
        return A.fit_power_law(tt, yy, c)

    def finite(yy, c=cov):
        return A.fit_saturating(tt, -yy, c)  # -y = -c - a t^-e = A - B t^-e

    out = {}
    for label, fit_of, model in (
        ("a t^-e", zero, lambda f: np.exp(f.params[0]) * tt ** f.params[1]),
        ("c + a t^-e", finite, lambda f: -(f.params[0] - f.params[1] * tt ** -f.params[2])),
    ):
        f = fit_of(y)
        fitted = model(f)
        p, _, _ = A.calibrated_p(
            f.chi2,
            lambda rows, fo=fit_of: np.array([fo(row).chi2 for row in rows]),
            fitted,
            y,
            reps,
        )
        out[label] = (f, p)
    return out, tt


def analyse(results: Path):
    lats = lattices(results)
    r = {"lats": lats, "mu": {}, "slopes": {}, "limits": {}}
    for lat in lats:
        for n in lat.sizes:
            r["mu"][n] = mu_study(lat, n)
            r["slopes"][n] = local_exponents(lat, n)
            r["limits"][n] = limit_fits(lat, n)
    old = results / "aging_square_site.nc"
    if old.exists():
        base = short.Lattice("aging_square_site", old)
        r["old_slopes"] = {n: local_exponents(base, n) for n in base.sizes}
    return r


def findings(r):
    F = []
    rows = []
    verdicts = []
    for n, (windows, tests) in sorted(r["mu"].items()):
        settled, drifting, _, _, const_late, mus, errs = settles(windows)
        ones = [t for t in tests if t.compatible.size and t.compatible[0] <= 1 <= t.compatible[-1]]
        late_tests = tests[-3:]
        if settled:
            value = A.fmt(
                float(np.mean(mus[-3:])), float(np.mean(errs[-3:])), 3, float(np.ptp(mus[-3:]) / 2)
            )
            if any(
                t.compatible.size and t.compatible[0] <= 1 <= t.compatible[-1] for t in late_tests
            ):
                verdicts.append(SUPPORTED)
                word = f"settles at {value}; 1 collapses in a late window: simple aging"
            elif all(
                not (t.compatible.size and t.compatible[0] <= 1 <= t.compatible[-1])
                for t in late_tests
            ):
                verdicts.append(NOT_SUPPORTED)
                word = f"settles at {value}, away from 1 (1 outside every late window's range)"
            else:
                verdicts.append(CANNOT_DECIDE)
                word = f"settles at {value}"
        elif drifting:
            verdicts.append(NOT_SUPPORTED)
            word = f"keeps drifting (one mu at t_w >= {DRIFT_FROM:g} N: {const_late.quality()})"
        else:
            verdicts.append(CANNOT_DECIDE)
            word = "neither settles nor is shown to drift"
        rows.append(
            f"N = {n}: mu = "
            + ", ".join(f"{m:.2f}" for m in mus)
            + f" (+- {np.min(errs):.2g}..{np.max(errs):.2g}) from t_w = "
            f"{windows.windows[0][0][0]:g}-{windows.windows[0][0][-1]:g} N to "
            f"{windows.windows[-1][0][0]:g}-{windows.windows[-1][0][-1]:g} N; {word}; mu = 1 "
            f"collapses in {len(ones)} of {len(tests)} windows"
        )
    if verdicts and all(v == SUPPORTED for v in verdicts):
        verdict = SUPPORTED
    elif verdicts and all(v == NOT_SUPPORTED for v in verdicts):
        verdict = NOT_SUPPORTED
    else:
        verdict = CANNOT_DECIDE
    F.append(
        A.Finding(
            "mu(t_w) settles at 1 (simple aging) at long waiting times",
            "; ".join(rows),
            verdict,
        )
    )
    parts, falling = [], []
    for n, le in sorted(r["slopes"].items()):
        ok = np.isfinite(le.values)
        parts.append(
            f"N = {n}: s = {le.values[ok][0]:.3g} +- {le.errors[ok][0]:.2g} at t = "
            f"{le.centres[ok][0] / n:.3g} N to {le.values[ok][-1]:.3g} +- "
            f"{le.errors[ok][-1]:.2g} at {le.centres[ok][-1] / n:.3g} N ("
            + (le.drift.quality() if le.drift is not None else "no drift test")
            + ")"
        )
        falling.append(
            le.drift is not None and le.drift.rejected and le.values[ok][-1] < le.values[ok][0]
        )
    verdict = SUPPORTED if all(falling) else CANNOT_DECIDE if any(falling) else NOT_SUPPORTED
    F.append(
        A.Finding(
            "The local exponent s = -d ln(1 - <rho>) / d ln t falls with t at fixed N",
            "; ".join(parts),
            verdict,
        )
    )
    sizes = sorted(r["slopes"])
    if len(sizes) >= 2:  # s at the same t/N: the smallest size against the largest
        a, b = r["slopes"][sizes[0]], r["slopes"][sizes[-1]]
        pairs = []
        for i, c in enumerate(a.centres / sizes[0]):
            j = int(np.argmin(np.abs(np.log(b.centres / sizes[-1] / c))))
            if abs(np.log(b.centres[j] / sizes[-1] / c)) < MATCH and np.isfinite(a.values[i]):
                pairs.append((c, a.values[i] - b.values[j], np.hypot(a.errors[i], b.errors[j])))
        lower = sum(d >= DRIFT * e for _, d, e in pairs)
        higher = sum(-d >= DRIFT * e for _, d, e in pairs)
        verdict = (
            SUPPORTED
            if lower == len(pairs) and pairs
            else (NOT_SUPPORTED if higher == len(pairs) and pairs else CANNOT_DECIDE)
        )
        F.append(
            A.Finding(
                f"s is lower at N = {sizes[-1]} than at N = {sizes[0]} at the same t/N",
                f"lower by {DRIFT:g} or more errors in {lower} of {len(pairs)} half-decade "
                f"windows (matched within half a grid spacing of t/N), higher in {higher}; "
                "differences "
                + ", ".join(f"{d:+.3f} +- {e:.2g} at {c:.3g} N" for c, d, e in pairs),
                verdict,
            )
        )
    for n, (fits, tt) in sorted(r["limits"].items()):
        (f0, p0), (f1, p1) = fits["a t^-e"], fits["c + a t^-e"]
        acc0, acc1 = p0 >= 0.003 and f0.chi2_dof <= 2, p1 >= 0.003 and f1.chi2_dof <= 2
        c, ec = -f1.value("a"), f1.error("a")  # (no error for a rejected form)
        if (acc0 and not acc1) or (acc0 and acc1 and abs(c) <= AGREE * ec):
            verdict = SUPPORTED
        elif acc1 and not acc0 and c > DRIFT * ec:
            verdict = NOT_SUPPORTED
        else:
            verdict = CANNOT_DECIDE
        F.append(
            A.Finding(
                f"1 - <rho> is heading to 0 (N = {n}, t = {tt[0] / n:.3g}-{tt[-1] / n:.3g} N)",
                f"a t^-e: chi2/dof = {f0.chi2_dof:.3g}, calibrated p = {p0:.2g} (e = "
                f"{-f0.value('z'):.3g}); c + a t^-e: chi2/dof = {f1.chi2_dof:.3g}, calibrated "
                f"p = {p1:.2g} (c = {A.fmt(c, ec)})",
                verdict,
                "the local exponent falls with t (above): a finite limit and a decay slower "
                "than any power law would both make it fall, so c is the limit of this form "
                "over this range of t",
            )
        )
    return F[: A.report.MAX_FINDINGS]


def write_page(r, docs: Path, results: Path) -> Path:
    lines = [
        "# Aging at long waiting times",
        "",
        "Written by `experiments/aging/analyze_long.py` from `experiments/aging/results/` "
        "by the plan committed before the runs ([docs/plans.md](../plans.md), section 2). "
        "Do not edit by hand.",
        "",
        A.findings_block(findings(r)),
        "",
        "Scenes read: "
        + "; ".join(
            f"{lat.key} (N = {', '.join(map(str, lat.sizes))}; samples "
            f"{', '.join(str(lat.runs[n].samples.size) for n in lat.sizes)}; t to "
            f"{lat.runs[lat.sizes[0]].t[-1] / lat.sizes[0]:g} N; t_w / N = "
            f"{', '.join(f'{t / lat.sizes[0]:g}' for t in lat.tw[lat.sizes[0]])})"
            for lat in r["lats"]
        )
        + (
            "; aging_long_N256 (N = 256) is not in results/ yet."
            if all(lat.key != "aging_long_N256" for lat in r["lats"])
            else "."
        ),
        "",
        "## Local exponents s of 1 - <rho> (half-decade windows)",
        "",
    ]
    for label, table in (("new runs", r["slopes"]), ("aging_square_site", r.get("old_slopes"))):
        if not table:
            continue
        lines += [f"### {label}", "", "| N | t/N | s |", "|---|---|---|"]
        for n, le in sorted(table.items()):
            for c, v, e in zip(le.centres, le.values, le.errors, strict=True):
                if np.isfinite(v):
                    lines.append(f"| {n} | {c / n:.3g} | {A.fmt(v, e)} |")
        lines.append("")
    lines.append(timings_line(results, ("aging_long",)))
    return scenes.write_page(docs, "long.md", lines)


def main(argv=None) -> int:
    def make(results, docs):
        return write_page(analyse(results), docs, results)

    return scenes.page_main(__doc__, HERE / "results", ROOT / "docs" / "aging", make, argv)


if __name__ == "__main__":
    sys.exit(main())
