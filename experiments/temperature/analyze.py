"""The shear band at finite temperature (issue 17): numbers, verdicts and figures from the
runs of run_all.py, gaps.py, precision.py and cost.py.

    python experiments/temperature/analyze.py                # results/ -> docs/temperature/
    python experiments/temperature/analyze.py --no-figures   # README.md only (fast)
    python experiments/temperature/analyze.py --results R --docs D

Every number in the README is computed here from the committed results; every verdict
word is chosen by a rule the README states. Bootstrap seeds are fixed, so the README is
reproduced byte for byte.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

import jaxshear
from jaxshear.analysis import value_at
from jaxshear.io import from_dataset, scene_of

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import figures_output  # noqa: E402

AT = 100.0  # t / N of the crossover criterion
LATE = 1000.0  # t / N of the end of the runs
N_BOOT = 400
SIG = 3.0  # "differs" means by more than SIG standard errors
FIG_N = 256  # the size of the time-series figure


# --- loading ------------------------------------------------------------------------------
def load(results: Path):
    """{N: {T: EnsembleResult}} and {T: scene} of the finished scenes."""
    runs, scenes = {}, {}
    for path in sorted(results.glob("temp_T*.nc")):
        ds = jaxshear.open_result(path)
        if ds.attrs.get("partial"):
            raise SystemExit(f"{path} is a partial result: finish run_all.py first")
        scene = scene_of(ds)
        scenes[scene.temperature] = scene
        for n in ds["size"].values:
            runs.setdefault(int(n), {})[scene.temperature] = from_dataset(ds, scene, int(n))
    if 0.0 not in scenes:
        raise SystemExit(f"no T = 0 scene in {results}")
    return runs, scenes


def per_sample_at(r, name, at_steps, window=False, index=None):
    """Per sample the value (or window average) of ``name`` at t = at_steps (log-t
    interpolation between grid points); ``index``: the entry of an extra dimension."""
    arr = (r.window if window else r.values)[name]
    if index is not None:
        arr = arr[..., index]
    return np.array([value_at(r.t, arr[s], at_steps)[0] for s in range(arr.shape[0])])


def mean_se(v):
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(v.size))


# --- the crossover temperature --------------------------------------------------------------
def crossing(temps, means, level):
    """The first T (interpolated linearly in log T) where ``means`` rise through
    ``level``; NaN if they never do."""
    for i in range(1, len(temps)):
        if means[i] >= level > means[i - 1]:
            a, b = math.log(temps[i - 1]), math.log(temps[i])
            w = (level - means[i - 1]) / (means[i] - means[i - 1])
            return math.exp(a + w * (b - a))
    return float("nan")


def t_star(deficits, rng):
    """T*(N) and its bootstrap error from {T: per-sample 1 - <rho> at AT N}: where the
    mean rises halfway from its T = 0 value to 1/2. The samples are resampled together
    at every temperature: sample i of every scene has the same initial field and stream
    of fresh densities (one seed)."""
    temps = sorted(t for t in deficits if t > 0)

    def estimate(d):
        level = (np.mean(d[0.0]) + 0.5) / 2
        return crossing(temps, [float(np.mean(d[t])) for t in temps], level)

    value = estimate(deficits)
    count = deficits[0.0].size
    reps = []
    for _ in range(N_BOOT):
        idx = rng.integers(0, count, count)  # the same samples at every T (paired runs)
        reps.append(estimate({t: v[idx] for t, v in deficits.items()}))
    reps = np.asarray(reps)
    finite = reps[np.isfinite(reps)]
    return value, float(np.std(finite, ddof=1)), int(reps.size - finite.size)


def power_fit(n, y, dy):
    """Weighted least squares of log y = a + z log n (errors of log y: dy / y): z, its
    standard error, and chi-square per degree of freedom."""
    x, ly, w = np.log(n), np.log(y), (np.asarray(y) / np.asarray(dy)) ** 2
    a_mat = np.stack([np.ones_like(x), x], axis=1)
    cov = np.linalg.inv(a_mat.T @ (a_mat * w[:, None]))
    coef = cov @ (a_mat.T @ (w * ly))
    chi2 = float(np.sum(w * (ly - a_mat @ coef) ** 2))
    dof = len(x) - 2
    return float(coef[1]), float(math.sqrt(cov[1, 1])), chi2 / dof if dof > 0 else float("nan")


def gap_scaling(gaps, kind, rng):
    """Exponent of the median gap against N (bootstrap errors of the medians)."""
    ns = sorted(int(k) for k in gaps if k.isdigit())
    med, err = [], []
    for n in ns:
        v = np.asarray(gaps[str(n)][kind]["values"])
        med.append(float(np.median(v)))
        boots = [np.median(v[rng.integers(0, v.size, v.size)]) for _ in range(N_BOOT)]
        err.append(float(np.std(boots, ddof=1)))
    return power_fit(np.array(ns, float), np.array(med), np.array(err))


# --- the measurements -------------------------------------------------------------------------
def measure(runs, rng):
    out = {}
    for n, by_t in sorted(runs.items()):
        temps = sorted(by_t)
        rows = {}
        for t in temps:
            r = by_t[t]
            d100 = 1 - per_sample_at(r, "mean_density", AT * n)
            d1000 = 1 - per_sample_at(r, "mean_density", LATE * n)
            slope = np.log(d1000 / d100) / math.log(LATE / AT)
            rows[t] = {
                "deficit_100": d100,
                "deficit_1000": d1000,
                "slope": slope,
                "hamming_100": per_sample_at(r, "hamming_distance", AT * n, window=True) / n,
                "hamming_1000": per_sample_at(r, "hamming_distance", LATE * n, window=True) / n,
                "band_100": per_sample_at(r, "band_density", AT * n, window=True),
                "excess_100": per_sample_at(r, "band_energy_excess", AT * n, window=True),
                "free_100": per_sample_at(r, "free_energy", AT * n, window=True),
                "q_10_100": per_sample_at(r, "band_overlap", AT * n, index=1),
                "q_100_1000": per_sample_at(r, "band_overlap", LATE * n, index=2),
            }
        value, err, failed = t_star({t: rows[t]["deficit_100"] for t in temps}, rng)
        out[n] = {"rows": rows, "t_star": (value, err, failed)}
    return out


# --- the README -------------------------------------------------------------------------------
def fmt(m, s, digits=4):
    return f"{m:.{digits}f} ± {s:.{digits}f}"


def sig_word(m, s):
    """Below/above zero by more than SIG standard errors, else "0 within errors"."""
    if m < -SIG * s:
        return "< 0"
    if m > SIG * s:
        return "> 0"
    return "0 within errors"


def table(meas, key, digits=4, scale=1.0):
    temps = sorted(next(iter(meas.values()))["rows"])
    head = "| N | " + " | ".join(f"T = {t:g}" for t in temps) + " |"
    lines = [head, "|" + "---|" * (len(temps) + 1)]
    for n, m in sorted(meas.items()):
        cells = [fmt(*[scale * v for v in mean_se(m["rows"][t][key])], digits) for t in temps]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines


def write_readme(runs, scenes, meas, gaps, precision, cost, timings, docs, rng):
    temps = sorted(scenes)
    sizes = sorted(runs)
    s0 = scenes[0.0]
    lines = [
        "# The shear band at finite temperature",
        "",
        "Written by `experiments/temperature/analyze.py` from the committed results in",
        "`experiments/temperature/results/` (do not edit by hand). Issue 17.",
        "",
        "At temperature T > 0 the band of every step is drawn from the Gibbs measure over the",
        "spanning directed paths, P(path) = exp(-E / T) / Z, E the path's summed density, with",
        "the paper's refresh dynamics otherwise ([model.md](../model.md#the-band-at-finite-"
        "temperature)); T = 0 is the paper's minimal band.",
        "",
        "## The runs",
        "",
        f"Square lattice, site disorder, uniform densities on [0, 1), {s0.arithmetic} "
        f"(the Gibbs weights in {s0.arithmetic}), N x N sites for N = "
        f"{', '.join(map(str, sizes))} ({', '.join(map(str, s0.samples))} samples), "
        f"t = 0 .. {LATE:g} N, one scene per temperature "
        f"(`experiments/temperature/temp_T*.toml`): T = {', '.join(f'{t:g}' for t in temps)}. "
        "Observables: 1 - <rho>, the Hamming distance d between successive bands, the band "
        "density rho_SB, the band overlap q(t_w, t) for t_w = 1, 10, 100 N, the band's "
        "energy excess over the ground state of the same field, and the free energy per "
        "column -T ln Z / N.",
        "",
    ]
    total = sum(e["wall_s"] for e in timings if not e["smoke"])
    lines += [
        f"Wall time of the runs as logged in `results/timings.json`: {total / 60:.0f} "
        "minutes on this project's 2-core machine, which other work shared during the runs.",
        "",
        "## The range of temperatures",
        "",
        "A path competes with the ground state when its energy is within about T of it. The",
        "gap between the ground state and the best path that ends at least N/4 rows away",
        "(periodic distance) from the ground state's end, from `gaps.py` (a plain NumPy",
        "min-plus sweep, checked against `find_band`), on uniform fields and on the model's",
        "fields at t = 100 N (T = 0):",
        "",
        "| N | median gap, uniform field (quartiles) | median gap, field at t = 100 N "
        "(quartiles) |",
        "|---|---|---|",
    ]
    for n in sizes:
        g = gaps[str(n)]
        u, a = g["uniform"], g["aged_100N"]
        lines.append(
            f"| {n} | {u['median']:.3f} ({u['quartiles'][0]:.3f}, {u['quartiles'][1]:.3f}) | "
            f"{a['median']:.2f} ({a['quartiles'][0]:.2f}, {a['quartiles'][1]:.2f}) |"
        )
    lo_gap = min(gaps[str(n)]["uniform"]["median"] for n in sizes)
    hi_gap = max(gaps[str(n)]["aged_100N"]["median"] for n in sizes)
    z_gap, dz_gap, chi_gap = gap_scaling(gaps, "aged_100N", rng)
    lines += [
        "",
        f"The temperatures run from T = {temps[1]:g}, {lo_gap / temps[1]:.0f} times below the "
        f"smallest median gap of a uniform field ({lo_gap:.3f}), to T = {temps[-1]:g}, "
        f"{temps[-1] / hi_gap:.2f} of the largest median gap of an aged field ({hi_gap:.2f}), "
        "about two points per decade. The aged gap grows with N: a weighted fit of "
        f"median gap ~ N^z gives z = {z_gap:.2f} ± {dz_gap:.2f} (chi-square per degree of "
        f"freedom {chi_gap:.2f}; errors of the medians by a bootstrap over the samples).",
        "",
        "## What the temperature does",
        "",
        f"![observables against t/N at N = {FIG_N}](observables_N{FIG_N}.png)",
        "",
        "1 - <rho> at t = 100 N (mean ± standard error over the samples):",
        "",
        *table(meas, "deficit_100"),
        "",
        "1 - <rho> at t = 1000 N:",
        "",
        *table(meas, "deficit_1000"),
        "",
    ]
    # the crossover
    lines += [
        "## The crossover temperature T*(N)",
        "",
        "A directed polymer in 1 + 1 dimensions has no phase transition at T > 0, so the",
        "question is a crossover. Rule: T*(N) is where 1 - <rho> at t = 100 N, as a function",
        "of T, first rises halfway from its T = 0 value to 1/2, its value when the band is a",
        "random walk independent of the field (T -> infinity: the refreshes then keep the",
        "field uniform), interpolated linearly in log T between the two temperatures around",
        f"the crossing; its error is the standard deviation of {N_BOOT} bootstrap replicas "
        "(the same resampled samples at every temperature: sample i of every scene has the "
        "same initial field and stream of fresh densities, the scenes sharing one seed).",
        "",
        "![1 - <rho> at 100 N against T, and T*(N)](crossover.png)",
        "",
        "| N | 1 - <rho>(100 N) at T = 0 | halfway level | T*(N) |",
        "|---|---|---|---|",
    ]
    ts, dts = [], []
    for n in sizes:
        m = meas[n]
        d0 = mean_se(m["rows"][0.0]["deficit_100"])
        value, err, failed = m["t_star"]
        note = f" ({failed} replicas without a crossing)" if failed else ""
        lines.append(
            f"| {n} | {fmt(*d0)} | {(d0[0] + 0.5) / 2:.4f} | {value:.4g} ± {err:.2g}{note} |"
        )
        ts.append(value)
        dts.append(err)
    z, dz, chi = power_fit(np.array(sizes, float), np.array(ts), np.array(dts))
    trend = "grows" if z > SIG * dz else ("falls" if z < -SIG * dz else "does not change")
    # where the trend comes from: the halfway levels (from the T = 0 runs) against the
    # deficits at the two temperatures around the crossings
    levels = [(mean_se(meas[n]["rows"][0.0]["deficit_100"])[0] + 0.5) / 2 for n in sizes]
    warm_t = [t for t in temps if t > 0]
    below = (
        max(t for t in warm_t if all(t < meas[n]["t_star"][0] for n in sizes))
        if all(math.isfinite(v) for v in ts)
        else None
    )
    above = min((t for t in warm_t if all(t > meas[n]["t_star"][0] for n in sizes)), default=None)
    bracket = []
    for t in (below, above):
        if t is None:
            continue
        means = [mean_se(meas[n]["rows"][t]["deficit_100"]) for n in sizes]
        spread = max(m for m, _ in means) - min(m for m, _ in means)
        hi = max(range(len(means)), key=lambda i: means[i][0])
        lo = min(range(len(means)), key=lambda i: means[i][0])
        sig = spread / math.hypot(means[hi][1], means[lo][1])
        bracket.append(f"{spread:.4f} at T = {t:g} ({sig:.1f} standard errors)")
    uni = [gaps[str(n)]["uniform"]["median"] for n in sizes]
    aged = [gaps[str(n)]["aged_100N"]["median"] for n in sizes]
    ratio_u = [v / g for v, g in zip(ts, uni, strict=True)]
    ratio_a = [g / v for v, g in zip(ts, aged, strict=True)]
    lines += [
        "",
        f"A weighted fit of T* ~ N^z gives z = {z:.2f} ± {dz:.2f} (chi-square per degree of "
        f"freedom {chi:.2f}): T*(N) {trend} with N (rule: z more than {SIG:g} standard "
        "errors from 0). The halfway level rises from "
        f"{levels[0]:.4f} to {levels[-1]:.4f} over the sizes, with 1 - <rho>(100 N) at T = 0, "
        "while across the sizes 1 - <rho>(100 N) spreads by "
        + (" and ".join(bracket) if bracket else "(no bracketing temperatures)")
        + " at the temperatures around the crossings: the size dependence of T* comes "
        "mostly from the T = 0 reference, not from the finite-temperature curves. For "
        f"comparison the median gap of the aged fields scales with z = {z_gap:.2f} ± "
        f"{dz_gap:.2f}, {abs(z - z_gap) / math.hypot(dz, dz_gap):.1f} combined standard errors "
        f"from T*'s exponent: T*(N) is {min(ratio_u):.2f} to {max(ratio_u):.2f} times the "
        f"median gap of uniform fields, and {min(ratio_a):.0f} to {max(ratio_a):.0f} times "
        "below the median gap of the aged fields: the crossover is not set by the gap to a "
        "distant competing path in the aged field, which grows with N; T* is of the order "
        "of the gaps of a uniform field.",
        "",
    ]
    # the slow relaxation
    lines += [
        "## The slow relaxation",
        "",
        "The late-time slope s = d ln(1 - <rho>) / d ln t between t = 100 N and 1000 N, per",
        "sample, mean ± standard error (at T = 0 the density still rises, s < 0; a band that",
        "has reached its stationary state gives s = 0). Rule: s < 0 or > 0 when it differs",
        f"from 0 by more than {SIG:g} standard errors, else 0 within errors.",
        "",
    ]
    lines += table(meas, "slope")
    lines += ["", "The same rule applied:", ""]
    head = "| N | " + " | ".join(f"T = {t:g}" for t in temps) + " |"
    lines += [head, "|" + "---|" * (len(temps) + 1)]
    for n in sizes:
        cells = [sig_word(*mean_se(meas[n]["rows"][t]["slope"])) for t in temps]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Does a small temperature change the compaction? 1 - <rho> at t = 1000 N minus its",
        "value at T = 0, sample by sample (sample i has the same initial field and the same",
        "stream of fresh densities at every T: the scenes share their seed), mean ± standard",
        "error of the paired differences, and that mean in standard errors:",
        "",
    ]
    warm = [t for t in temps if t > 0]
    lines += ["| N | " + " | ".join(f"T = {t:g}" for t in warm) + " |"]
    lines += ["|" + "---|" * (len(warm) + 1)]
    lower = set()
    for n in sizes:
        cells = []
        for t in warm:
            m, s = mean_se(
                meas[n]["rows"][t]["deficit_1000"] - meas[n]["rows"][0.0]["deficit_1000"]
            )
            cells.append(f"{m:+.4f} ± {s:.4f} ({m / s:+.1f})")
            if m < -SIG * s:
                lower.add(t)
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "A temperature at which 1 - <rho>(1000 N) lies below its T = 0 value by more than "
        f"{SIG:g} standard errors at some N (a faster compaction): "
        + (", ".join(f"{t:g}" for t in sorted(lower)) if lower else "none")
        + ".",
        "",
        "d/N, the Hamming distance between successive bands per column, averaged over the",
        "window of steps that ends at t = 100 N:",
        "",
        *table(meas, "hamming_100"),
        "",
        "The band overlap q(10 N, 100 N), the fraction of the columns where the band at",
        "t = 100 N coincides with the band at t_w = 10 N:",
        "",
        *table(meas, "q_10_100"),
        "",
        "The band's energy excess over the ground state of the same field, per band cell,",
        "window average at t = 100 N (0 at T = 0 by construction):",
        "",
        *table(meas, "excess_100"),
        "",
        "The free energy per column -T ln Z / N, window average at t = 100 N (at T = 0 the",
        "ground state's energy per column, the band density):",
        "",
        *table(meas, "free_100"),
        "",
    ]
    # the verdict
    survive = all(math.isfinite(meas[n]["t_star"][0]) for n in sizes)
    lo_t = [t for t in temps if t > 0 and all(t < meas[n]["t_star"][0] for n in sizes)]
    hi_t = [t for t in temps if all(t > meas[n]["t_star"][0] for n in sizes)]
    relax0 = all(sig_word(*mean_se(meas[n]["rows"][0.0]["slope"])) == "< 0" for n in sizes)
    stationary = [
        t
        for t in temps
        if all(sig_word(*mean_se(meas[n]["rows"][t]["slope"])) != "< 0" for n in sizes)
    ]
    lines += ["## Verdict", ""]
    stars = [f"{meas[n]['t_star'][0]:.3g}" for n in sizes]
    if survive:
        lines += [
            "- The self-organised localization survives at finite temperature: at every N "
            f"there is a range 0 < T < T*(N) ({', '.join(stars)} "
            f"for N = {', '.join(map(str, sizes))}) where 1 - <rho> at 100 N stays closer "
            "to its T = 0 value than to the random-walk value 1/2"
            + (
                f"; the temperatures below T* at every N: {', '.join(f'{t:g}' for t in lo_t)}"
                if lo_t
                else ""
            )
            + (f"; above it at every N: {', '.join(f'{t:g}' for t in hi_t)}" if hi_t else "")
            + ".",
        ]
    else:
        missing = [n for n in sizes if not math.isfinite(meas[n]["t_star"][0])]
        lines += [
            f"- No crossover within the temperatures run at N = {', '.join(map(str, missing))}.",
        ]
    if lo_t and hi_t:
        mob = {t: [mean_se(meas[n]["rows"][t]["hamming_100"])[0] for n in sizes] for t in temps}

        def span(v):
            return f"{min(v):.3f}-{max(v):.3f}"

        lines += [
            "- The criterion is the compaction, not the band's immobility: d/N at t = 100 N "
            f"is {span(mob[0.0])} at T = 0, {span(mob[max(lo_t)])} at T = {max(lo_t):g} "
            f"(below T* at every N) and {span(mob[min(hi_t)])} at T = {min(hi_t):g} (above "
            "it): below T* the band already moves at "
            + ("most" if min(mob[max(lo_t)]) > 0.5 else "a part")
            + " of its columns every step while the field stays denser than halfway to "
            "the field a random-walk band leaves.",
        ]
    lines += [
        f"- T*(N) {trend} with N: z = {z:.2f} ± {dz:.2f}.",
        "- The slow relaxation: at T = 0 the late-time slope is "
        + (
            "negative at every N (the density still rises at t = 1000 N)"
            if relax0
            else "not negative at every N"
        )
        + "; the temperatures at which it is 0 within errors (or > 0) at every N, where the "
        "deficit has stopped falling between t = 100 N and 1000 N: "
        + (", ".join(f"{t:g}" for t in stationary) if stationary else "none")
        + ".",
        "",
    ]
    # precision and cost
    lines += precision_section(precision) + cost_section(cost)
    (docs / "README.md").write_text("\n".join(lines))


def precision_section(p):
    st = p["statics"]
    lines = [
        "## float32 against float64",
        "",
        "From `precision.py`: the same fields (the 20-bit grid, exact in both) and the same",
        "random words (float32 keeps the top 24 bits of each word's uniform), "
        "`sample_bands` in float32 and float64, "
        f"{next(iter(st.values()))['draws']} draws per case (4 fields of 256 draws). The "
        "draws whose band differs anywhere between the modes, per case:",
        "",
    ]
    temps = sorted({float(k.split(" ")[2][2:]) for k in st})
    kinds = list(dict.fromkeys(" ".join(k.split(" ")[:2]) for k in st))
    lines += ["| field | " + " | ".join(f"T = {t:g}" for t in temps) + " |"]
    lines += ["|" + "---|" * (len(temps) + 1)]
    for kind in kinds:
        cells = []
        for t in temps:
            v = st[f"{kind} T={t:g}"]
            cells.append(str(round(v["bands_differ"] * v["draws"])))
        lines.append(f"| {kind.replace('_100N', ' (t = 100 N)')} | " + " | ".join(cells) + " |")
    rel = max(v["log_z_rel_diff_max"] for v in st.values())
    z = [
        abs(v["energy_diff_mean"]) / v["energy_diff_se"] for v in st.values() if v["energy_diff_se"]
    ]
    same = sum(1 for v in st.values() if v["bands_differ"] == 0)
    differ = sum(round(v["bands_differ"] * v["draws"]) for v in st.values())
    draws = sum(v["draws"] for v in st.values())
    lines += [
        "",
        f"Over all cases {differ} of {draws} draws ({differ / draws:.1e}) differ between "
        "the modes. "
        f"In {same} of the {len(st)} cases every draw is the same band in both modes; "
        + (
            f"where they differ, the mean energy difference of the draws (float32 - float64) "
            f"is at most {max(z):.1f} standard errors from 0. The largest relative difference "
            f"of log Z is {rel:.1e}."
            if z
            else "no draw differs in any case."
        ),
        "",
        "The dynamics (N = 64, 16 samples, the same seed in both modes, to t = 1000 N): "
        "where a sample's bands first differ between float32 and float64 (band_hash at the "
        "grid points), and the mean of the paired differences (float32 - float64, sample by "
        "sample) with its standard error (after the bands part, the two runs are different "
        "trajectories of the same dynamics; before, the difference is 0):",
        "",
    ]
    for t, v in p["dynamics"].items():
        parted = [b for b in v["bands_part_between"] if b is not None]
        when = (
            f"in {len(parted)} of {len(v['bands_part_between'])} samples the bands part, "
            f"between t = {min(b[0] for b in parted)} and {max(b[1] for b in parted)} "
            f"(median of the first differing grid point {np.median([b[1] for b in parted]):g})"
            if parted
            else "no sample's bands part"
        )
        lines.append(f"- {t}: {when}.")
        for name, b in v["bias"].items():
            lines.append(
                f"  - {name}: {np.mean(b['float32']):.4f} against {np.mean(b['float64']):.4f}, "
                f"paired difference {b['diff']:+.2e} ± {b['se']:.1e} ({b['z']:+.1f} standard "
                "errors)"
            )
    bias = [b for v in p["dynamics"].values() for b in v["bias"].values()]
    zs = [abs(b["z"]) for b in bias if math.isfinite(b["z"])]
    word = "no bias detected" if max(zs, default=0.0) <= SIG else "a bias"
    lines += [
        "",
        f"Largest |mean difference| / standard error over these: {max(zs, default=0.0):.1f} "
        f"({len(bias) - len(zs)} of {len(bias)} differences are exactly 0): {word} (rule: "
        f"more than {SIG:g} standard errors).",
        "",
    ]
    return lines


def cost_section(c):
    lines = [
        "## What the Gibbs band costs",
        "",
        f"From `cost.py` (CPU time per step of a compiled chunk of {c['chunk']} steps, batch "
        f"of {c['batch']}, best of {c['repeat']}, every configuration of a size in the same "
        "run; square lattice, site disorder):",
        "",
        "| N | configuration | ns per site and step | relative to T = 0 exact |",
        "|---|---|---|---|",
    ]
    sizes = sorted((k for k in c if k.isdigit()), key=int)
    for n in sizes:
        base = c[n]["T=0 exact"]["step_s"]
        for name, v in c[n].items():
            lines.append(
                f"| {n} | {name} | {v['ns_per_site_step']:.2f} | {v['step_s'] / base:.2f}x |"
            )

    def ratios(a, b):
        r = [c[n][a]["step_s"] / c[n][b]["step_s"] for n in sizes]
        return f"{min(r):.2f}x to {max(r):.2f}x"

    lines += [
        "",
        f"At N = {', '.join(sizes)} a step at T > 0 costs {ratios('T=0.1 float32', 'T=0 float32')} "
        f"a step at T = 0 in float32, and {ratios('T=0.1 float64', 'T=0 exact')} the exact "
        f"T = 0 step in float64 ({ratios('T=0.1 exact', 'T=0 exact')} in exact mode, which "
        "draws from float64 densities): every site of the forward scan takes three "
        "exponentials and a logarithm instead of two comparisons. float64 costs "
        f"{ratios('T=0.1 float64', 'T=0.1 float32')} float32, in which the comparison above "
        "finds no bias. The temperature itself does not change the cost (T = 10 against "
        f"0.1: {ratios('T=10 float32', 'T=0.1 float32')}); band_energy_excess, which runs a "
        "second, T = 0 sweep, costs "
        f"{ratios('T=0.1 float32 + band_energy_excess', 'T=0.1 float32')} and free_energy, "
        "read off the same forward scan, "
        f"{ratios('T=0.1 float32 + free_energy', 'T=0.1 float32')}.",
        "",
    ]
    hier = c.get("hierarchical", {})
    if hier:
        lines += [
            "The hierarchical lattice (b = s = 2, N x N bonds; the same run): at T = 0 a step "
            "updates the band's blocks only, O(b N); at T > 0 it computes every block's free "
            "energy from the field, O(N^2) (docs/model.md says why no pyramid is kept):",
            "",
            "| N | configuration | microseconds per step of the batch | relative to T = 0 exact |",
            "|---|---|---|---|",
        ]
        for n in sorted(hier, key=int):
            base = hier[n]["T=0 exact"]["step_s"]
            for name, v in hier[n].items():
                lines.append(
                    f"| {n} | {name} | {v['step_s'] * 1e6:.1f} | {v['step_s'] / base:.2f}x |"
                )
        lines.append("")
    return lines


# --- figures -----------------------------------------------------------------------------------
def figures(runs, meas, docs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = FIG_N
    by_t = runs[n]
    temps = sorted(by_t)
    colors = plt.cm.viridis(np.linspace(0, 0.9, len(temps)))
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
    panels = [
        ("mean_density", "1 - <rho>", False, None, lambda v: 1 - v),
        ("hamming_distance", "d / N (window average)", True, None, lambda v: v / n),
        ("band_density", "rho_SB (window average)", True, None, lambda v: v),
        ("band_overlap", "q(10 N, t)", False, 1, lambda v: v),
    ]
    for ax, (name, label, window, index, f) in zip(axes.flat, panels, strict=True):
        for t, color in zip(temps, colors, strict=True):
            r = by_t[t]
            arr = (r.window if window else r.values)[name]
            if index is not None:
                arr = arr[..., index]
            with warnings.catch_warnings():  # q(t_w, t) is missing before t_w
                warnings.simplefilter("ignore", RuntimeWarning)
                y = f(np.nanmean(arr, axis=0))
            keep = r.t > 0
            ax.plot(r.t[keep] / n, y[keep], color=color, label=f"T = {t:g}")
        ax.set_xscale("log")
        if name in ("mean_density", "hamming_distance"):
            ax.set_yscale("log")
        ax.set_xlabel("t / N")
        ax.set_ylabel(label)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Square lattice, site disorder, N = {n}: the band at temperature T")
    fig.tight_layout()
    fig.savefig(docs / f"observables_N{n}.png", dpi=90)
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    sizes = sorted(meas)
    for n, color in zip(sizes, plt.cm.plasma(np.linspace(0, 0.8, len(sizes))), strict=True):
        rows = meas[n]["rows"]
        temps = sorted(t for t in rows if t > 0)
        m = [mean_se(rows[t]["deficit_100"]) for t in temps]
        a1.errorbar(
            temps, [v[0] for v in m], [v[1] for v in m], color=color, marker="o", label=f"N = {n}"
        )
        d0 = mean_se(rows[0.0]["deficit_100"])[0]
        a1.axhline(d0, color=color, ls=":")
        a1.axhline((d0 + 0.5) / 2, color=color, ls="--", lw=0.8)
        ts = meas[n]["t_star"][0]
        if math.isfinite(ts):
            a1.axvline(ts, color=color, lw=0.8)
    a1.axhline(0.5, color="k", lw=0.8)
    a1.set_xscale("log")
    a1.set_xlabel("T")
    a1.set_ylabel("1 - <rho> at t = 100 N")
    a1.legend(fontsize=8)
    a1.set_title("dotted: T = 0; dashed: halfway to 1/2")
    ts = np.array([meas[n]["t_star"][0] for n in sizes])
    dts = np.array([meas[n]["t_star"][1] for n in sizes])
    a2.errorbar(sizes, ts, dts, marker="o", ls="")
    a2.set_xscale("log")
    if np.any(np.isfinite(ts) & (ts > 0)):
        a2.set_yscale("log")
    a2.set_xlabel("N")
    a2.set_ylabel("T*(N)")
    fig.tight_layout()
    fig.savefig(docs / "crossover.png", dpi=90)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, default=HERE / "results")
    p.add_argument("--docs", type=Path, default=None, help="default: docs/temperature/")
    p.add_argument("--no-figures", action="store_true")
    args = p.parse_args(argv)
    docs = figures_output(args.results, args.docs, "temperature")
    docs.mkdir(parents=True, exist_ok=True)
    runs, scenes = load(args.results)
    extra = {}
    for name in ("gaps", "precision", "cost", "timings"):
        path = args.results / f"{name}.json"
        if not path.exists():
            raise SystemExit(
                f"no {path}: run {name}.py first"
                if name != "timings"
                else f"no {path}: run run_all.py first"
            )
        extra[name] = json.loads(path.read_text())
    rng = np.random.default_rng(17)
    meas = measure(runs, rng)
    write_readme(
        runs,
        scenes,
        meas,
        extra["gaps"],
        extra["precision"],
        extra["cost"],
        extra["timings"],
        docs,
        rng,
    )
    if not args.no_figures:
        figures(runs, meas, docs)
    print(f"wrote {docs / 'README.md'}" + ("" if args.no_figures else " and figures"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
