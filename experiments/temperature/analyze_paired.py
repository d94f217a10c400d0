"""The paired finite-temperature study (issue 28), analysed by the plan of docs/plans.md
(section 1) with jaxshear.analysis: the compaction and mobility crossovers with their
statistical and systematic errors, their dependence on N, the directed polymer's
intermediate-disorder variable T N^(-1/4) against a calibrated collapse, and annealing.

python experiments/temperature/analyze_paired.py                 # docs/temperature/README.md
python experiments/temperature/analyze_paired.py --docs DIR      # the page elsewhere

Reads ``results/paired_T*.nc`` and ``results/anneal_T*.nc`` (finished, merged files:
run_all.py); every number on the page is computed here from them.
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

N_BOOT = 400  # bootstrap replicas of a crossing (samples resampled, paired across T)
SEED = 28
SPLITS = 200  # split-half null of a collapse
COMPACTION = 0.3  # 1 - <rho>(100 N) of the compaction crossover
COMPACTION_LEVELS = (0.25, 0.35)  # its threshold alternatives
EXCESS = 0.05  # energy excess per band cell of the second compaction criterion
EXCESS_LEVELS = (0.03, 0.08)
MOBILITY = 0.5  # d / N of the mobility crossover
MOBILITY_LEVELS = (0.4, 0.6)
AT, LATE = 100.0, 300.0  # t / N of the criteria and of their time alternative
DP_EXPONENT = 0.25  # the variable T N^(-1/4)
EXPONENTS = np.round(np.arange(-0.5, 0.75 + 1e-9, 0.025), 3)  # the scan of a in T N^-a
ANNEAL_TIMES = (10.0, 30.0, 100.0, 300.0)
ANNEAL_Z = 3.5  # |z| that a single one of the 24 annealing tests must reach (Bonferroni)
ANNEAL_NULL_Z = 2.5  # every |z| below this: no effect (95 % bounds quoted)


# --- loading ------------------------------------------------------------------------------
def load(results: Path, prefix: str) -> dict:
    """{T: Dataset} of the finished scenes ``PREFIX_T*.nc``."""
    out = {}
    for path in sorted(results.glob(f"{prefix}_T*.nc")):
        ds = jaxshear.open_result(path)
        if ds.attrs.get("partial"):
            raise SystemExit(f"{path} is a partial result: finish run_all.py first")
        out[jaxshear.scene_of(ds).temperature] = ds
    return dict(sorted(out.items()))


def sizes_of(ds) -> list[int]:
    return [int(n) for n in ds["size"].values]


def per_sample(ds, n: int, name: str, t_over_n: float, window: bool = False) -> np.ndarray:
    """Each sample's value of ``name`` at t = t_over_n * N (interpolated in log t)."""
    one = ds.sel(size=n)
    count = int(one["n_samples"])
    var = f"{name}_window_per_sample" if window else f"{name}_per_sample"
    ps = one[var].values[:count]
    return A.samples_at(one["t"].values, ps, [t_over_n * n])[:, 0]


def deficit(ds, n, t_over_n):
    return 1.0 - per_sample(ds, n, "mean_density", t_over_n)


def mobility(ds, n, t_over_n):
    return per_sample(ds, n, "hamming_distance", t_over_n, window=True) / n


def excess(ds, n, t_over_n):
    return per_sample(ds, n, "band_energy_excess", t_over_n, window=True)


OBSERVABLE = {"compaction": deficit, "excess": excess, "mobility": mobility}


def matrix(runs: dict, n: int, quantity: str, t_over_n: float):
    """(temperatures > 0 at size n, samples x temperatures): the paired design's
    per-sample values (sample i is the same initial field in every column)."""
    temps = [T for T, ds in runs.items() if T > 0 and n in sizes_of(ds)]
    cols = [OBSERVABLE[quantity](runs[T], n, t_over_n) for T in temps]
    return np.array(temps), np.column_stack(cols)


# --- the crossovers -----------------------------------------------------------------------
def crossover(runs, n, quantity, level, alternatives):
    """The crossing of ``quantity`` through ``level`` at t = 100 N in ln T (primary),
    with its statistical error and the systematic one: the largest shift over the
    interpolations (linear, PCHIP, spline), linear in T, t = 300 N and the ``alternatives``
    levels. Returns (Crossing, syst, {alternative: value})."""
    temps, y = matrix(runs, n, quantity, AT)
    kw = {"n_boot": N_BOOT, "seed": SEED}
    main = A.crossing_with_systematics(temps, y, level, log_x=True, **kw)
    alt = {
        "linear in T": A.interpolated_crossing(temps, np.nanmean(y, 0), level, log_x=False),
        f"t = {LATE:g} N": A.interpolated_crossing(*_late(runs, n, quantity), level, log_x=True),
    }
    for lv in alternatives:
        alt[f"level {lv:g}"] = A.interpolated_crossing(temps, np.nanmean(y, 0), lv, log_x=True)
    shifts = [abs(v - main.value) for v in alt.values() if np.isfinite(v)]
    syst = max([main.syst, *shifts]) if shifts else main.syst
    return main, syst, alt


def same_criterion_syst(c, alt) -> float:
    """The systematic of a crossing without its threshold alternatives (the levels taken
    as criteria of their own): the interpolations, linear in T and t = 300 N."""
    shifts = [abs(v - c.value) for k, v in alt.items() if not k.startswith("level")]
    return max([c.syst, *[s for s in shifts if np.isfinite(s)]])


def _late(runs, n, quantity):
    temps, y = matrix(runs, n, quantity, LATE)
    return temps, np.nanmean(y, 0)


def scaling(sizes, values, stat, syst):
    """One value for all N (stat and syst combined) and a power law N^z (stat only, the
    sizes independent)."""
    total = np.hypot(stat, syst)
    return A.constancy_test(values, total), A.fit_power_law(sizes, values, total)


# --- the intermediate-disorder collapse ---------------------------------------------------
def collapse(runs, sizes, quantity):
    """S of the curves y_N(T) (t = 100 N, T > 0) against ln(T N^-a) for a on
    :data:`EXPONENTS`, the split-half null of the same curves, and the verdicts at
    a = 1/4 and a = 0."""
    curves = []
    for n in sizes:
        temps, y = matrix(runs, n, quantity, AT)
        curves.append((n, temps, y))

    def curve_of(x, ps):
        m, e = A.mean_sem(ps)
        return np.log(x), m, e

    def scaled(a):
        return [(temps * float(n) ** -a, y) for n, temps, y in curves]

    null = A.split_half_null(scaled(0.0), curve_of, splits=SPLITS, seed=SEED)
    q95 = float(np.quantile(null, A.collapse.ACCEPT_QUANTILE))
    profile = {
        float(a): A.collapse_quality([curve_of(x, ps) for x, ps in scaled(a)])[0] for a in EXPONENTS
    }
    best = min(profile, key=lambda a: profile[a] if np.isfinite(profile[a]) else np.inf)
    inside = [a for a, s in profile.items() if s <= q95]
    at = {
        a: A.verdict_against(A.collapse_quality([curve_of(x, ps) for x, ps in scaled(a)])[0], null)
        for a in (0.0, DP_EXPONENT)
    }
    s_at = {
        a: A.collapse_quality([curve_of(x, ps) for x, ps in scaled(a)])[0]
        for a in (0.0, DP_EXPONENT)
    }
    return {
        "null95": q95,
        "null997": float(np.quantile(null, A.collapse.REJECT_QUANTILE)),
        "best": best,
        "s_best": profile[best],
        "inside": (min(inside), max(inside)) if inside else None,
        "verdict": at,
        "s": s_at,
        "curves": curves,
    }


def predicted_512(runs, col, quantity):
    """N = 512 against the master curve of N = 256 at the least-S exponent: the largest
    |z| of the N = 512 means against the N = 256 curve interpolated at the same scaled
    temperature (in ln T), or None where N = 512 is missing."""
    ref = {n: (t, y) for n, t, y in col["curves"]}
    if 256 not in ref or not any(512 in sizes_of(ds) for ds in runs.values()):
        return None
    t512, y512 = matrix(runs, 512, quantity, AT)
    t256, y256 = ref[256]
    m256, e256 = A.mean_sem(y256)
    m512, e512 = A.mean_sem(y512)
    a = col["best"]
    at = np.log(t512 * (256 / 512) ** a)  # the N = 256 temperature of the same T N^-a
    keep = (at >= np.log(t256[0])) & (at <= np.log(t256[-1]))
    if not keep.any():
        return None
    mi = np.interp(at[keep], np.log(t256), m256)
    ei = np.interp(at[keep], np.log(t256), e256)
    z = (m512[keep] - mi) / np.hypot(e512[keep], ei)
    return float(np.max(np.abs(z))), int(keep.sum()), a


# --- annealing ----------------------------------------------------------------------------
def annealing(anneal):
    """The paired differences Delta = (1 - <rho>)_T - (1 - <rho>)_0 at each time, size and
    T > 0: {(T, N, t/N): (mean, standard error, z)}."""
    cold = anneal.get(0.0)
    out = {}
    if cold is None:
        return out
    for T, ds in anneal.items():
        if T == 0:
            continue
        A.require_paired(cold, ds)
        for n in sizes_of(ds):
            for tn in ANNEAL_TIMES:
                d = deficit(ds, n, tn) - deficit(cold, n, tn)
                m, e = float(np.mean(d)), float(np.std(d, ddof=1) / np.sqrt(d.size))
                out[(T, n, tn)] = (m, e, m / e if e > 0 else np.nan)
    return out


# --- the page -----------------------------------------------------------------------------
def verdict_of_scaling(const, power, signs):
    """The plan's rule for "T_x depends on N": supported when one value for all N is
    rejected and the sign of T_x(N_max) - T_x(N_min) is the same under every alternative;
    not supported when one value is accepted and |z| < 0.05 at 95 %; else cannot be
    decided."""
    if const.rejected and len(set(signs)) == 1:
        return SUPPORTED
    if not const.rejected and not power.rejected:
        z, e = power.value("z"), power.error("z")
        if np.isfinite(e) and abs(z) + 1.96 * e < 0.05:
            return NOT_SUPPORTED
    return CANNOT_DECIDE


def analyse(results: Path):
    paired = load(results, "paired")
    anneal = load(results, "anneal")
    if 0.0 not in paired:
        raise SystemExit("results: paired_T0.nc is missing: run run_all.py first")
    pairs = {T: A.pairing(paired[0.0], ds) for T, ds in paired.items() if T > 0}
    sizes = sorted({n for ds in paired.values() for n in sizes_of(ds)})
    grid_sizes = [n for n in sizes if all(n in sizes_of(ds) for ds in paired.values())]
    out = {"paired": paired, "anneal": anneal, "pairs": pairs, "sizes": sizes}
    out["grid_sizes"] = grid_sizes
    cross = {}
    for quantity, level, alts in (
        ("compaction", COMPACTION, COMPACTION_LEVELS),
        ("excess", EXCESS, EXCESS_LEVELS),
        ("mobility", MOBILITY, MOBILITY_LEVELS),
    ):
        rows = {}
        for n in sizes:
            c, syst, alt = crossover(paired, n, quantity, level, alts)
            rows[n] = (c, syst, alt)
        found = [n for n in sizes if np.isfinite(rows[n][0].value)]
        fits = None
        if len(found) >= 2:
            fits = scaling(
                np.array(found, float),
                np.array([rows[n][0].value for n in found]),
                np.array([rows[n][0].stat for n in found]),
                np.array([rows[n][1] for n in found]),
            )
        signs = []
        if len(found) >= 2:
            lo, hi = found[0], found[-1]
            signs.append(np.sign(rows[hi][0].value - rows[lo][0].value))
            for key in rows[lo][2]:
                a, b = rows[lo][2][key], rows[hi][2][key]
                if np.isfinite(a) and np.isfinite(b):
                    signs.append(np.sign(b - a))
        per_level = {}
        for lv in (level, *alts):  # each level a criterion of its own
            got = {n: crossover(paired, n, quantity, lv, ()) for n in sizes}
            ok = [n for n in sizes if np.isfinite(got[n][0].value)]
            if len(ok) >= 2:
                vals = np.array([got[n][0].value for n in ok])
                stat = np.array([got[n][0].stat for n in ok])
                syst = np.array([same_criterion_syst(got[n][0], got[n][2]) for n in ok])
                const, power = scaling(np.array(ok, float), vals, stat, syst)
                lo, hi = got[ok[0]], got[ok[-1]]
                signs_lv = [np.sign(vals[-1] - vals[0])] + [
                    np.sign(hi[2][k] - lo[2][k])
                    for k in lo[2]
                    if np.isfinite(lo[2][k]) and np.isfinite(hi[2][k])
                ]
                per_level[lv] = (
                    ok, vals, const, power, signs_lv[0],
                    verdict_of_scaling(const, power, signs_lv),
                )  # fmt: skip
        cross[quantity] = {
            "rows": rows,
            "found": found,
            "fits": fits,
            "signs": signs,
            "levels": per_level,
        }
    out["cross"] = cross
    out["collapse"] = {q: collapse(paired, grid_sizes, q) for q in ("compaction", "mobility")}
    out["pred512"] = {
        q: predicted_512(paired, out["collapse"][q], q) for q in ("compaction", "mobility")
    }
    out["anneal_tests"] = annealing(anneal)
    return out


def findings(r) -> list:
    F = []
    bad = {T: why for T, why in r["pairs"].items() if why}
    F.append(
        A.Finding(
            "Sample i has the same initial field at every temperature (the paired design)",
            f"jaxshear.analysis.pairing passes {len(r['pairs']) - len(bad)} of "
            f"{len(r['pairs'])} scenes against T = 0 (one seed, {r['paired'][0.0].attrs['seed']})",
            SUPPORTED if not bad else NOT_SUPPORTED,
            "every statistic across temperatures below is paired" if not bad else str(bad),
        )
    )
    names = {
        "compaction": ("T_c", f"1 - <rho>(100 N) crosses {COMPACTION:g}"),
        "excess": ("T_e", f"the energy excess per band cell (100 N) crosses {EXCESS:g}"),
        "mobility": ("T_m", f"d/N (window average at 100 N) crosses {MOBILITY:g}"),
    }
    for quantity, (sym, what) in names.items():
        c = r["cross"][quantity]
        vals = ", ".join(
            f"{A.fmt(c['rows'][n][0].value, c['rows'][n][0].stat, 3, c['rows'][n][1])}"
            for n in c["found"]
        )
        sizes = ", ".join(str(n) for n in c["found"])
        fits = c["fits"]
        if fits is None:
            F.append(A.Finding(f"{sym}(N): {what}", "too few sizes", CANNOT_DECIDE))
            continue
        const, power = fits
        verdict = verdict_of_scaling(const, power, c["signs"])
        ptxt = power.describe("z", 2) if not power.rejected else power.quality()
        F.append(
            A.Finding(
                f"{sym} depends on N ({what}, in ln T; value +- stat +- syst)",
                f"{sym} = {vals} at N = {sizes}; one value for all N: {const.quality()}; "
                f"N^z: {ptxt}; sign of {sym}({c['found'][-1]}) - {sym}({c['found'][0]}) "
                f"the same under {sum(s == c['signs'][0] for s in c['signs'])} of "
                f"{len(c['signs'])} alternatives",
                verdict,
                "syst, as planned: the largest shift over the interpolations, linear in T, "
                "t = 300 N and the threshold levels; with each level a criterion of its own "
                "(syst without the levels): " + _levels_text(c["levels"]),
            )
        )
    for quantity, label in (("compaction", "1 - <rho>(100 N)"), ("mobility", "d/N(100 N)")):
        col = r["collapse"][quantity]
        v14, v0 = col["verdict"][DP_EXPONENT], col["verdict"][0.0]
        if v14 == A.COLLAPSES and v0 != A.COLLAPSES:
            verdict = SUPPORTED
        elif v14 == A.DOES_NOT_COLLAPSE:
            verdict = NOT_SUPPORTED
        else:
            verdict = CANNOT_DECIDE
        rng = (
            f"a = {col['inside'][0]:g} .. {col['inside'][1]:g} collapse"
            if col["inside"]
            else "no a collapses"
        )
        F.append(
            A.Finding(
                f"{label} at N = {', '.join(map(str, r['grid_sizes']))} is one function of "
                "the directed polymer's T N^(-1/4)",
                f"S = {col['s'][DP_EXPONENT]:.3g} ({v14}) against S = {col['s'][0.0]:.3g} for T "
                f"itself ({v0}); split-half null 95 % {col['null95']:.3g}, 99.7 % "
                f"{col['null997']:.3g}; least S {col['s_best']:.3g} at a = {col['best']:g} in "
                f"T N^-a; {rng}",
                verdict,
            )
        )
    tests = r["anneal_tests"]
    if tests:
        zs = {k: v[2] for k, v in tests.items()}
        low = min(zs, key=lambda k: zs[k])
        neg_both = {
            T
            for T in {k[0] for k in zs}
            if all(
                any(zs[(T, n, tn)] <= -ANNEAL_Z for tn in ANNEAL_TIMES) for n in {k[1] for k in zs}
            )
        }
        if neg_both:
            verdict = SUPPORTED
        elif all(abs(z) < ANNEAL_NULL_Z for z in zs.values()):
            verdict = NOT_SUPPORTED
        else:
            verdict = CANNOT_DECIDE
        m, e, z = tests[low]
        bound = max(abs(v[0]) + 1.96 * v[1] for v in tests.values())
        F.append(
            A.Finding(
                "A small temperature speeds the compaction (paired, T = 0.003, 0.01, 0.03 "
                f"against T = 0; {len(tests)} tests, Bonferroni: one at |z| >= {ANNEAL_Z})",
                f"the lowest z is {z:.2f} (Delta = {A.fmt(m, e)} at T = {low[0]:g}, N = "
                f"{low[1]}, t = {low[2]:g} N); |z| < {ANNEAL_NULL_Z} in "
                f"{sum(abs(v) < ANNEAL_NULL_Z for v in zs.values())} of {len(zs)}; "
                f"every |Delta| below {bound:.2g} at 95 %",
                verdict,
            )
        )
    return F


def _levels_text(levels) -> str:
    parts = []
    for lv, (ok, vals, const, _power, sign, verdict) in levels.items():
        trend = "rises" if sign > 0 else "falls" if sign < 0 else "is flat"
        parts.append(
            f"level {lv:g}: {A.fmt(vals[0])} to {A.fmt(vals[-1])} ({trend} from N = {ok[0]} "
            f"to {ok[-1]}), one value {'rejected' if const.rejected else 'accepted'} "
            f"({const.brief(2)}): {verdict}"
        )
    return "; ".join(parts)


def write_page(r, docs: Path, results: Path) -> Path:
    lines = [
        "# The shear band at finite temperature: the paired runs",
        "",
        "Written by `experiments/temperature/analyze_paired.py` from the committed results "
        "in `experiments/temperature/results/` (`paired_T*.nc`, `anneal_T*.nc`) with "
        "`jaxshear.analysis`, by the plan committed before the runs "
        "([docs/plans.md](../plans.md), section 1). Do not edit by hand.",
        "",
        A.findings_block(findings(r)),
        "",
    ]
    lines += _tables(r, results)
    return scenes.write_page(docs, "README.md", lines)


def _tables(r, results: Path) -> list[str]:
    out = ["## The crossovers", ""]
    for quantity, title in (
        ("compaction", f"T_c: 1 - <rho>(100 N) = {COMPACTION:g}"),
        ("excess", f"T_e: energy excess per band cell = {EXCESS:g}"),
        ("mobility", f"T_m: d/N = {MOBILITY:g}"),
    ):
        c = r["cross"][quantity]
        rows = c["rows"]
        keys = list(next(iter(rows.values()))[2])
        out += [
            f"### {title}",
            "",
            "| N | value +- stat | syst | interpolations (half range) | " + " | ".join(keys) + " |",
            "|---|---|---|---|" + "---|" * len(keys),
        ]
        for n, (cr, syst, alt) in rows.items():
            out.append(
                f"| {n} | {A.fmt(cr.value, cr.stat)} | {syst:.2g} | {cr.syst:.2g} | "
                + " | ".join(A.fmt(alt[k]) for k in keys)
                + " |"
            )
        out.append("")
    out += ["## Timings", "", timings_line(results, ("paired_", "anneal_"))]
    return out


def main(argv=None) -> int:
    def make(results, docs):
        return write_page(analyse(results), docs, results)

    return scenes.page_main(__doc__, HERE / "results", ROOT / "docs" / "temperature", make, argv)


if __name__ == "__main__":
    sys.exit(main())
