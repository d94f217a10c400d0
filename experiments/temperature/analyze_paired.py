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
            A.fmt(
                c["rows"][n][0].value,
                c["rows"][n][0].stat,
                3,
                same_criterion_syst(c["rows"][n][0], c["rows"][n][2]),
            )
            for n in c["found"]
        )
        sizes = ", ".join(str(n) for n in c["found"])
        fits = c["fits"]
        if fits is None:
            F.append(A.Finding(f"{sym}(N): {what}", "too few sizes", CANNOT_DECIDE))
            continue
        const, power = fits
        planned = verdict_of_scaling(const, power, c["signs"])
        verdict = per_level_verdict(c["levels"])
        ptxt = power.describe("z", 2) if not power.rejected else power.quality()
        F.append(
            A.Finding(
                f"{sym} depends on N ({what}, in ln T; value +- stat +- syst)",
                f"{sym} = {vals} at N = {sizes}; with each threshold a criterion of its own "
                "(syst: the interpolations, linear in T, t = 300 N): " + _levels_text(c["levels"]),
                verdict,
                f"the common verdict of the {len(c['levels'])} thresholds, a change of plan "
                "after the data (see 'Changes of plan'); the plan's reading, with the "
                f"thresholds in the syst: one value for all N {const.quality()}, N^z {ptxt}: "
                f"{planned}",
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
        pred = r["pred512"][quantity]
        ptext = (
            f"; N = 512 against the N = 256 curve at a = {pred[2]:g}: largest |z| "
            f"{pred[0]:.3g} over {pred[1]} temperatures"
            if pred
            else ""
        )
        F.append(
            A.Finding(
                f"{label} at N = {', '.join(map(str, r['grid_sizes']))} is one function of "
                "the directed polymer's T N^(-1/4)",
                f"S = {col['s'][DP_EXPONENT]:.3g} ({v14}) against S = {col['s'][0.0]:.3g} for T "
                f"itself ({v0}); split-half null 95 % {col['null95']:.3g}, 99.7 % "
                f"{col['null997']:.3g}; least S {col['s_best']:.3g} at a = {col['best']:g} in "
                f"T N^-a; {rng}{ptext}",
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
                "the rule: supported if some Delta < 0 at |z| >= 3.5 with the same T below 0 "
                f"at both N, not supported if every |z| < {ANNEAL_NULL_Z}; neither holds: "
                f"{sum(abs(v) >= ANNEAL_NULL_Z for v in zs.values())} tests lie beyond "
                f"{ANNEAL_NULL_Z}, {sum(v <= -ANNEAL_NULL_Z for v in zs.values())} of them "
                f"below 0 (none beyond -{ANNEAL_Z}) and the others slowings (next finding)",
            )
        )
        slow = sorted(
            {
                T
                for T in {k[0] for k in zs}
                if all(
                    any(zs[(T, n, tn)] >= ANNEAL_Z for tn in ANNEAL_TIMES)
                    for n in {k[1] for k in zs}
                )
            }
        )
        high = max(zs, key=lambda k: zs[k])
        m, e, z = tests[high]
        F.append(
            A.Finding(
                "A small temperature slows the compaction (the other side of the plan's "
                "question, tested with the same Bonferroni threshold)",
                f"the highest z is {z:.2f} (Delta = {A.fmt(m, e)} at T = {high[0]:g}, N = "
                f"{high[1]}, t = {high[2]:g} N); Delta > 0 at z >= {ANNEAL_Z} at both N for "
                + (f"T = {', '.join(f'{T:g}' for T in slow)}" if slow else "no T"),
                SUPPORTED if slow else CANNOT_DECIDE,
                "a question put after the data, but the plan's 24 tests at |z| >= 3.5 are "
                "two-sided, so this side is within the same 1.1 % family-wise rate",
            )
        )
    return F


def per_level_verdict(levels) -> str:
    """The verdict of "T_x depends on N" when each threshold is a criterion of its own:
    the verdict all thresholds share, else cannot be decided."""
    verdicts = {v[-1] for v in levels.values()}
    return verdicts.pop() if len(verdicts) == 1 else CANNOT_DECIDE


def _levels_text(levels) -> str:
    parts = []
    for lv, (ok, vals, const, power, sign, verdict) in levels.items():
        trend = "rises" if sign > 0 else "falls" if sign < 0 else "is flat"
        ptxt = (
            f"rejected ({power.brief(2)})"
            if power.rejected
            else f"z = {A.fmt(power.value('z'), power.error('z'), 2)} ({power.brief(2)})"
        )
        parts.append(
            f"level {lv:g}: {A.fmt(vals[0])} to {A.fmt(vals[-1])} ({trend} from N = {ok[0]} "
            f"to {ok[-1]}), one value {'rejected' if const.rejected else 'accepted'} "
            f"({const.brief(2)}), N^z {ptxt}: {verdict}"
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
    lines += _runs(r, results)
    lines += _curves(r)
    lines += _tables(r, results)
    lines += _collapse(r)
    lines += _annealing(r)
    lines += _decide(r)
    lines += ["## Timings", "", timings_line(results, ("paired_", "anneal_")), ""]
    return scenes.write_page(docs, "README.md", lines)


def _temps(ds_by_t) -> str:
    return ", ".join(f"{T:g}" for T in ds_by_t)


def _runs(r, results: Path) -> list[str]:
    paired, anneal = r["paired"], r["anneal"]
    cold = paired[0.0]
    counts = {n: int(cold.sel(size=n)["n_samples"]) for n in sizes_of(cold)}
    at512 = [T for T, ds in paired.items() if 512 in sizes_of(ds)]
    steps = jaxshear.scene_of(cold).t_over_N
    out = [
        "## The runs",
        "",
        "At T > 0 the band of every step is drawn from the Gibbs measure over the spanning "
        "directed paths, P(path) = exp(-E / T) / Z, E the path's summed density, with the "
        "paper's refresh otherwise ([model.md](../model.md#the-band-at-finite-temperature)); "
        "T = 0 is the paper's minimal band. Square lattice, site disorder, uniform "
        "densities on [0, 1), float32 (the Gibbs weights in float32: "
        "[precision.md](precision.md) compares float64), N x N sites, t = 0 .. "
        f"{steps:g} N, one scene per temperature (`experiments/temperature/paired_T*.toml`) "
        f"with one seed ({cold.attrs['seed']}), so that sample i has the same initial field "
        "at every T: "
        f"T = {_temps(paired)} at N = "
        + ", ".join(f"{n} ({counts[n]} samples)" for n in counts if n != 512)
        + (
            f"; N = 512 ({counts[512]} samples) at T = {', '.join(f'{T:g}' for T in at512)}"
            if 512 in counts
            else ""
        )
        + ". Observables: 1 - <rho>, the Hamming distance d between successive bands, the "
        "band density rho_SB and the band's energy excess over the ground state of the same "
        "field.",
        "",
    ]
    if anneal:
        a0 = next(iter(anneal.values()))
        acount = {n: int(a0.sel(size=n)["n_samples"]) for n in sizes_of(a0)}
        out += [
            f"Annealing (`anneal_T*.toml`, seed {a0.attrs['seed']}): T = {_temps(anneal)} at "
            + ", ".join(f"N = {n} ({k} samples)" for n, k in acount.items())
            + f", to t = {jaxshear.scene_of(a0).t_over_N:g} N, paired in the same way.",
            "",
        ]
    out += [
        "These runs supersede the earlier temperature scenes (`temp_T*.toml`, T = 0.01 .. "
        "10, seeds 1700 to 1707, so every comparison across T was unpaired, to t = 1000 N "
        "at N <= 256): their scenes, results and page were removed; the gaps, float32 "
        "against float64 and the cost of the Gibbs band, which did not depend on them, are "
        "now [precision.md](precision.md).",
        "",
        "## Changes of plan",
        "",
        "- The plan ([plans.md](../plans.md), section 1) put the threshold levels (0.25 and "
        "0.35 for T_c, 0.03 and 0.08 for T_e, 0.4 and 0.6 for T_m) among the systematics of "
        "a crossover. A level is another criterion, not an error of this one: it moves the "
        "crossing by 0.04 to 0.16, far more than the sizes differ, so the plan's reading can "
        "never decide. After the data, each level is read as a criterion of its own (its "
        'systematic: the interpolations, linear in T, t = 300 N), and "T_x depends on N" '
        "takes the verdict all levels share; the plan's verdict is given beside it. This "
        "asks more of the claim, not less: it must hold at every level.",
        "- T = 0.175 was added at N <= 256 after the first runs, by the issue's rule (a "
        "crossing between grid temperatures more than a factor 1.3 apart gets one between): "
        "T_e fell between 0.15 and 0.2. At N = 512 the grid starts at T = 0.2, so T_e(512) "
        "is not bracketed.",
        "- Annealing: the plan asked whether a small temperature *speeds* the compaction. "
        "Most of the tests beyond its null line are of the other sign (the findings count "
        "them); that side is reported with the same threshold (the plan's tests are "
        "two-sided).",
        "",
    ]
    return out


def _curves(r) -> list[str]:
    paired = r["paired"]
    out = [
        "## The curves",
        "",
        "Mean +- standard error over the samples at t = 100 N (d/N and the energy excess per "
        "band cell: window averages ending there):",
        "",
    ]
    for quantity, title in (
        ("compaction", "1 - <rho>"),
        ("excess", "energy excess per band cell"),
        ("mobility", "d/N"),
    ):
        out += [
            f"{title}:",
            "",
            "| N | " + " | ".join(f"T = {T:g}" for T in paired) + " |",
            "|---|" + "---|" * len(paired),
        ]
        for n in r["sizes"]:
            cells = []
            for ds in paired.values():
                if n not in sizes_of(ds):
                    cells.append("")
                    continue
                m, e = A.mean_sem(OBSERVABLE[quantity](ds, n, AT))
                cells.append(A.fmt(m, e))
            out.append(f"| {n} | " + " | ".join(cells) + " |")
        out.append("")
    return out


def _collapse(r) -> list[str]:
    out = [
        "## The intermediate-disorder variable",
        "",
        "S (the collapse statistic of `jaxshear.analysis.collapse_quality`) of the curves at "
        f"N = {', '.join(map(str, r['grid_sizes']))} against ln(T N^-a), T > 0; the "
        f"split-half null ({SPLITS} splits) of the same curves sets the lines:",
        "",
        "| quantity | S at a = 0 | S at a = 1/4 | least S (at a) | null 95 % | null 99.7 % |",
        "|---|---|---|---|---|---|",
    ]
    for quantity, label in (("compaction", "1 - <rho>(100 N)"), ("mobility", "d/N(100 N)")):
        c = r["collapse"][quantity]
        out.append(
            f"| {label} | {c['s'][0.0]:.3g} | {c['s'][DP_EXPONENT]:.3g} | {c['s_best']:.3g} "
            f"({c['best']:g}) | {c['null95']:.3g} | {c['null997']:.3g} |"
        )
    out += [
        "",
        "The null is small because the paired samples make each curve precise; the curves of "
        "different N then differ by more than their errors at every exponent a.",
        "",
    ]
    return out


def _annealing(r) -> list[str]:
    tests = r["anneal_tests"]
    if not tests:
        return []
    temps = sorted({k[0] for k in tests})
    sizes = sorted({k[1] for k in tests})
    out = [
        "## Annealing",
        "",
        "Delta = (1 - <rho>)_T - (1 - <rho>)_0, paired sample by sample (mean +- standard "
        "error, z):",
        "",
        "| T | N | " + " | ".join(f"t = {tn:g} N" for tn in ANNEAL_TIMES) + " |",
        "|---|---|" + "---|" * len(ANNEAL_TIMES),
    ]
    for T in temps:
        for n in sizes:
            cells = []
            for tn in ANNEAL_TIMES:
                m, e, z = tests[(T, n, tn)]
                cells.append(f"{A.fmt(m, e)} ({z:+.1f})")
            out.append(f"| {T:g} | {n} | " + " | ".join(cells) + " |")
    at01 = [v for k, v in tests.items() if k[0] == 0.01]
    if at01:
        zmin = min(v[2] for v in at01)
        zmax = max(v[2] for v in at01)
        out += [
            "",
            "The earlier hint (T = 0.01 below T = 0 by 2.6 standard errors in the unpaired "
            f"runs) against the plan's rule: paired, T = 0.01 gives z = {zmin:+.2f} to "
            f"{zmax:+.2f} over its {len(at01)} tests, none beyond {ANNEAL_Z}.",
        ]
    out.append("")
    return out


def _decide(r) -> list[str]:
    rows = r["cross"]["mobility"]["rows"]
    found = r["cross"]["mobility"]["found"]
    excess = r["cross"]["excess"]["found"]
    out = ["## What would decide the open questions", ""]
    level = r["cross"]["mobility"]["levels"].get(MOBILITY)
    if len(found) >= 2 and level and not level[3].rejected:
        a, b = found[-2], found[-1]
        z = level[3].value("z")
        out.append(
            f"- Whether T_m saturates: it moved by {rows[b][0].value - rows[a][0].value:+.4f} "
            f"from N = {a} to {b}, where the power law N^z fitted at level {MOBILITY:g} "
            f"(z = {z:.2g}) predicts about {rows[a][0].value * ((b / a) ** z - 1):+.4f}: "
            f"N = {2 * b} at the temperatures around T_m would tell a power law from a "
            "finite limit."
        )
    if excess and max(excess) < max(r["sizes"]):
        out.append(
            f"- T_e at N = {max(r['sizes'])}: its grid starts at T = 0.2, above T_e; "
            "T = 0.15 and 0.175 there would bracket it."
        )
    out += [
        "- Annealing: whether T <= 0.01 speeds the compaction at all needs more samples; "
        "the 95 % bound above says how small an effect these data exclude.",
        "",
    ]
    return out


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
            "| N | value +- stat | syst, the plan's | syst, one level | interpolations "
            "(half range) | " + " | ".join(keys) + " |",
            "|---|---|---|---|---|" + "---|" * len(keys),
        ]
        for n, (cr, syst, alt) in rows.items():
            out.append(
                f"| {n} | {A.fmt(cr.value, cr.stat)} | {A.fmt(syst, digits=2)} | "
                f"{A.fmt(same_criterion_syst(cr, alt), digits=2)} | {A.fmt(cr.syst, digits=2)} | "
                + " | ".join(A.fmt(alt[k]) for k in keys)
                + " |"
            )
        out.append("")
    return out


def main(argv=None) -> int:
    def make(results, docs):
        return write_page(analyse(results), docs, results)

    return scenes.page_main(__doc__, HERE / "results", ROOT / "docs" / "temperature", make, argv)


if __name__ == "__main__":
    sys.exit(main())
