"""The shear band at finite temperature (issues 17 and 26): numbers, verdicts and figures
from the runs of run_all.py, gaps.py, precision.py and cost.py.

    python experiments/temperature/analyze.py                # results/ -> docs/temperature/
    python experiments/temperature/analyze.py --no-figures   # README.md only (fast)
    python experiments/temperature/analyze.py --results R --docs D

Every number in the README is computed here from the committed results with
jaxshear.analysis; every verdict is built once (:func:`verdicts`) and both the findings
block and the tables below it are written from it. The scenes have seeds of their own, so
every statistic across temperatures is unpaired (each scene's samples resampled on their
own). Bootstrap seeds are fixed, so the README is reproduced byte for byte.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import jaxshear
from jaxshear.analysis import (
    CANNOT_DECIDE,
    METHODS,
    NOT_SUPPORTED,
    SUPPORTED,
    Crossing,
    Finding,
    Fit,
    SizeDependence,
    crossing_with_systematics,
    findings_block,
    fit_power_law,
    fmt,
    mean_sem,
    pairing,
    size_dependence,
    value_at,
    z_score,
)
from jaxshear.files.io import from_dataset, scene_of

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import figures_output  # noqa: E402

AT = 100.0  # t / N of the crossovers
LATE = 1000.0  # t / N of the end of the runs: the time-of-evaluation systematic
TIMES = (AT, LATE)
N_BOOT = 400  # bootstrap replicas of a crossing (each scene's samples resampled on their own)
SEED = 26  # the bootstrap seed of every crossing
SIG = 3.0  # "differs" means by more than SIG standard errors
COMPACTION_LEVEL = 0.3  # 1 - <rho> of the compaction crossover
SCAN_LEVELS = (0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45)  # its threshold scan
MOBILITY_LEVEL = 0.5  # d / N of the band-mobility crossover
FIG_N = 256  # the size of the time-series figure
METHOD_NAMES = {"linear": "linear", "pchip": "PCHIP", "spline": "cubic spline"}


# --- loading ------------------------------------------------------------------------------
def load(results: Path):
    """{N: {T: EnsembleResult}}, {T: scene} and {T: Dataset} of the finished scenes."""
    runs, scenes, datasets = {}, {}, {}
    for path in sorted(results.glob("temp_T*.nc")):
        ds = jaxshear.open_result(path)
        if ds.attrs.get("partial"):
            raise SystemExit(f"{path} is a partial result: finish run_all.py first")
        scene = scene_of(ds)
        scenes[scene.temperature] = scene
        datasets[scene.temperature] = ds
        for n in ds["size"].values:
            runs.setdefault(int(n), {})[scene.temperature] = from_dataset(ds, scene, int(n))
    if 0.0 not in scenes:
        raise SystemExit(f"no T = 0 scene in {results}")
    return runs, scenes, datasets


def per_sample_at(r, name, at_steps, window=False, index=None):
    """Per sample the value (or window average) of ``name`` at t = at_steps (log-t
    interpolation between grid points); ``index``: the entry of an extra dimension."""
    arr = (r.window if window else r.values)[name]
    if index is not None:
        arr = arr[..., index]
    return np.array([value_at(r.t, arr[s], at_steps)[0] for s in range(arr.shape[0])])


# --- the measurements -------------------------------------------------------------------------
def measure(runs):
    """{N: {T: {quantity: per-sample values}}}."""
    out = {}
    for n, by_t in sorted(runs.items()):
        rows = {}
        for t in sorted(by_t):
            r = by_t[t]
            d100 = 1 - per_sample_at(r, "mean_density", AT * n)
            d1000 = 1 - per_sample_at(r, "mean_density", LATE * n)
            rows[t] = {
                "deficit_100": d100,
                "deficit_1000": d1000,
                "slope": np.log(d1000 / d100) / math.log(LATE / AT),
                "hamming_100": per_sample_at(r, "hamming_distance", AT * n, window=True) / n,
                "hamming_1000": per_sample_at(r, "hamming_distance", LATE * n, window=True) / n,
                "excess_100": per_sample_at(r, "band_energy_excess", AT * n, window=True),
                "free_100": per_sample_at(r, "free_energy", AT * n, window=True),
                "q_10_100": per_sample_at(r, "band_overlap", AT * n, index=1),
            }
        out[n] = rows
    return out


def key_at(name, time):
    return f"{name}_{time:g}"


def mean_of(meas, n, t, key):
    return mean_sem(meas[n][t][key])[0]


# --- the pairing of the scenes ----------------------------------------------------------------
@dataclass(frozen=True)
class Pairing:
    """Whether the scenes are paired samples: each scene's seed, the reason
    :func:`jaxshear.analysis.pairing` gives against the T = 0 scene ("" if paired), the
    count of samples whose initial <rho> equals that of the same sample at T = 0 (of all
    compared), and each scene's <rho>(0) of sample 0 at the smallest size."""

    seeds: dict
    reasons: dict
    same_initial: int
    compared: int
    first_rho0: dict
    first_size: int

    @property
    def paired(self) -> bool:
        return not any(self.reasons.values())


def check_pairing(datasets) -> Pairing:
    base = datasets[0.0]
    seeds = {t: int(ds.attrs["seed"]) for t, ds in sorted(datasets.items())}
    reasons = {t: pairing(base, ds) for t, ds in sorted(datasets.items()) if t > 0}
    same = compared = 0
    n0 = int(min(base["size"].values))
    first = {}
    for t, ds in sorted(datasets.items()):
        for n in base["size"].values:
            k = min(int(base["n_samples"].sel(size=n)), int(ds["n_samples"].sel(size=n)))
            a = base["mean_density_per_sample"].sel(size=n).isel(point=0).values[:k]
            b = ds["mean_density_per_sample"].sel(size=n).isel(point=0).values[:k]
            if t > 0:
                same += int(np.sum(a == b))
                compared += k
        first[t] = float(ds["mean_density_per_sample"].sel(size=n0).isel(point=0, sample=0))
    return Pairing(seeds, reasons, same, compared, first, n0)


# --- crossovers -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Crossover:
    """One crossover temperature: where the ensemble mean of ``quantity`` (one value per
    sample and scene), as a function of T, crosses ``level``, at each size, at t = 100 N
    and 1000 N (``by_time``), interpolated in log T (three interpolations); ``in_t`` the
    same interpolations in T instead of log T (the choice of variable); ``brackets`` the
    scenes' temperatures on either side of the crossing at 100 N."""

    name: str
    quantity: str
    level: float
    sizes: list
    by_time: dict
    in_t: dict
    brackets: dict
    dependence: dict

    def at(self, time=AT):
        return self.by_time[time]

    def values(self, time=AT, digits=3) -> str:
        """'0.399 +- 0.0016 +- 0.0066, ... at N = 64, 128, 256'."""
        cells = [fmt(c.value, c.stat, digits, c.syst) for c in self.by_time[time]]
        return f"{', '.join(cells)} at N = {', '.join(map(str, self.sizes))}"

    def bracket_text(self) -> str:
        pairs = sorted(set(self.brackets.values()))
        return " or ".join(f"T = {a:g} and {b:g}" for a, b in pairs)

    def time_shift(self) -> list:
        """Relative change of each size's crossing from 100 N to 1000 N."""
        return [b.value / a.value - 1 for a, b in zip(self.at(AT), self.at(LATE), strict=True)]

    def variable_shift(self) -> list:
        """Relative change of each size's crossing when interpolated in T, not log T."""
        return [b.value / a.value - 1 for a, b in zip(self.at(AT), self.in_t[AT], strict=True)]


def warm(meas, n):
    return [t for t in sorted(meas[n]) if t > 0]


def crossing_of(meas, n, quantity, level, log_x=True, seed=SEED) -> Crossing:
    """The crossing through a fixed ``level`` of the scenes at T > 0 of size n (each
    scene's samples resampled on their own: the scenes are independent)."""
    temps = warm(meas, n)
    return crossing_with_systematics(
        temps, [meas[n][t][quantity] for t in temps], level, log_x, n_boot=N_BOOT, seed=seed
    )


def bracket(temps, means, level):
    """The two temperatures whose means lie on either side of ``level`` first."""
    side = np.sign(means[0] - level)
    k = next((i for i in range(1, len(means)) if np.sign(means[i] - level) != side), None)
    return (temps[k - 1], temps[k]) if k is not None else (math.nan, math.nan)


def crossover(meas, name, quantity, level) -> Crossover:
    sizes = sorted(meas)
    by_time = {
        time: [crossing_of(meas, n, key_at(quantity, time), level) for n in sizes] for time in TIMES
    }
    in_t = {AT: [crossing_of(meas, n, key_at(quantity, AT), level, log_x=False) for n in sizes]}
    brackets = {}
    for n in sizes:
        temps = warm(meas, n)
        brackets[n] = bracket(
            temps, [mean_of(meas, n, t, key_at(quantity, AT)) for t in temps], level
        )
    dependence = {time: size_dependence(sizes, by_time[time]) for time in TIMES}
    return Crossover(name, quantity, level, sizes, by_time, in_t, brackets, dependence)


@dataclass(frozen=True)
class ScanRow:
    level: float
    by_time: dict  # {time: [Crossing per size]}
    dependence: dict  # {time: SizeDependence}


def compaction_scan(meas) -> list[ScanRow]:
    """The compaction crossover against its level (a threshold scan), at 100 N and 1000 N."""
    sizes = sorted(meas)
    rows = []
    for level in SCAN_LEVELS:
        by_time = {
            time: [crossing_of(meas, n, key_at("deficit", time), level) for n in sizes]
            for time in TIMES
        }
        rows.append(
            ScanRow(level, by_time, {t: size_dependence(sizes, c) for t, c in by_time.items()})
        )
    return rows


@dataclass(frozen=True)
class HalfwayRule:
    """The rule this document replaces: T* where 1 - <rho> rises halfway from its T = 0
    value to 1/2, now with unpaired bootstrap errors and its three interpolations, at
    100 N and 1000 N; ``reference`` 1 - <rho> at T = 0 (mean, error) per size and time."""

    sizes: list
    by_time: dict
    dependence: dict
    reference: dict


def halfway_rule(meas) -> HalfwayRule:
    sizes = sorted(meas)
    by_time, reference = {}, {}
    for time in TIMES:
        key = key_at("deficit", time)
        by_time[time] = [
            crossing_with_systematics(
                sorted(meas[n]),
                [meas[n][t][key] for t in sorted(meas[n])],
                lambda m: (m[0] + 0.5) / 2,  # the T = 0 scene is the first
                n_boot=N_BOOT,
                seed=SEED,
            )
            for n in sizes
        ]
        reference[time] = [mean_sem(meas[n][0.0][key]) for n in sizes]
    return HalfwayRule(
        sizes,
        by_time,
        {time: size_dependence(sizes, by_time[time]) for time in TIMES},
        reference,
    )


# --- the other verdicts -----------------------------------------------------------------------
def pct(x: float, digits: int = 1) -> str:
    """A relative change as a signed percentage ('+1.4 %'), 0 without a sign."""
    text = f"{100 * x:+.{digits}f}"
    return ("0" if float(text) == 0 else text) + " %"


def sig_word(m, s):
    """Below/above zero by more than SIG standard errors, else "0 within errors"."""
    if m < -SIG * s:
        return "< 0"
    if m > SIG * s:
        return "> 0"
    return "0 within errors"


def temps_text(temps) -> str:
    return ", ".join(f"{t:g}" for t in temps) if temps else "none"


def span(values, digits=3) -> str:
    lo, hi = min(values), max(values)
    return (
        f"{lo:.{digits}f}"
        if f"{lo:.{digits}f}" == f"{hi:.{digits}f}"
        else (f"{lo:.{digits}f}-{hi:.{digits}f}")
    )


@dataclass(frozen=True)
class Localization:
    """d/N at t = 100 N per temperature (one mean per size), the temperatures where the
    band is localized (d/N below MOBILITY_LEVEL at every size), those below the
    compaction crossover at every size, and those of them where the band moves."""

    mobility: dict
    localized: list
    below_tc: list
    moving_below_tc: list


def localization(meas, compaction: Crossover) -> Localization:
    sizes = sorted(meas)
    temps = sorted(meas[sizes[0]])
    mob = {t: [mean_of(meas, n, t, "hamming_100") for n in sizes] for t in temps}
    localized = [t for t in temps if max(mob[t]) < MOBILITY_LEVEL]
    t_c = min(c.value for c in compaction.at(AT))
    below = [t for t in temps if 0 < t < t_c]
    moving = [t for t in below if max(mob[t]) >= MOBILITY_LEVEL]
    return Localization(mob, localized, below, moving)


@dataclass(frozen=True)
class Relaxation:
    """The late-time slope s = d ln(1 - <rho>) / d ln t between 100 N and 1000 N per size
    and temperature (mean, error over the samples of one scene), its word by the SIG rule,
    and the temperatures where it is < 0 at every size, not < 0 at every size, or mixed."""

    slopes: dict
    falling: list
    stopped: list
    mixed: list


def relaxation(meas) -> Relaxation:
    sizes = sorted(meas)
    temps = sorted(meas[sizes[0]])
    slopes = {n: {t: mean_sem(meas[n][t]["slope"]) for t in temps} for n in sizes}
    words = {t: [sig_word(*slopes[n][t]) for n in sizes] for t in temps}
    falling = [t for t in temps if all(w == "< 0" for w in words[t])]
    stopped = [t for t in temps if all(w != "< 0" for w in words[t])]
    mixed = [t for t in temps if t not in falling and t not in stopped]
    return Relaxation(slopes, falling, stopped, mixed)


@dataclass(frozen=True)
class SmallT:
    """1 - <rho>(1000 N) at T > 0 minus its value at T = 0, unpaired (difference of the
    means, errors in quadrature: the scenes are independent), per size and temperature:
    (difference, error, z); the temperatures where |z| <= SIG at every size and the first
    temperature from which every warmer one differs."""

    diffs: dict
    unchanged: list
    changed_from: float


def small_t(meas) -> SmallT:
    sizes = sorted(meas)
    temps = [t for t in sorted(meas[sizes[0]]) if t > 0]
    diffs = {}
    for n in sizes:
        ref = mean_sem(meas[n][0.0]["deficit_1000"])
        diffs[n] = {}
        for t in temps:
            m = mean_sem(meas[n][t]["deficit_1000"])
            diffs[n][t] = (m[0] - ref[0], math.hypot(m[1], ref[1]), z_score(m, ref))
    unchanged = [t for t in temps if all(abs(diffs[n][t][2]) <= SIG for n in sizes)]
    changed = [t for t in temps if t not in unchanged]
    first = next(
        (t for t in changed if all(u < t for u in unchanged) and all(c >= t for c in changed)),
        math.nan,
    )
    return SmallT(diffs, unchanged, first)


def precision_summary(p) -> dict:
    """The float32-against-float64 numbers of precision.json that the text quotes."""
    st = p["statics"]
    z = [
        abs(v["energy_diff_mean"]) / v["energy_diff_se"] for v in st.values() if v["energy_diff_se"]
    ]
    bias = [b for v in p["dynamics"].values() for b in v["bias"].values()]
    zs = [abs(b["z"]) for b in bias if math.isfinite(b["z"])]
    return {
        "differ": sum(round(v["bands_differ"] * v["draws"]) for v in st.values()),
        "draws": sum(v["draws"] for v in st.values()),
        "same": sum(1 for v in st.values() if v["bands_differ"] == 0),
        "cases": len(st),
        "static_z": max(z, default=math.nan),
        "log_z_rel": max(v["log_z_rel_diff_max"] for v in st.values()),
        "dynamic_z": max(zs, default=0.0),
        "comparisons": len(bias),
        "exact_zero": len(bias) - len(zs),
    }


def gap_fit(gaps, kind) -> tuple[list, list, Fit]:
    """Median gap per size with its bootstrap error over the samples (fixed seed), and
    the fit median gap ~ N^z."""
    rng = np.random.default_rng(SEED)
    ns = sorted(int(k) for k in gaps if k.isdigit())
    med, err = [], []
    for n in ns:
        v = np.asarray(gaps[str(n)][kind]["values"])
        med.append(float(np.median(v)))
        boots = [np.median(v[rng.integers(0, v.size, v.size)]) for _ in range(N_BOOT)]
        err.append(float(np.std(boots, ddof=1)))
    return med, err, fit_power_law(np.array(ns, float), np.array(med), np.array(err))


# --- the verdicts: built once, the findings block and the tables are written from them ------
@dataclass(frozen=True)
class Verdicts:
    pairing: Pairing
    compaction: Crossover
    scan: list
    mobility: Crossover
    halfway: HalfwayRule
    localization: Localization
    relaxation: Relaxation
    small_t: SmallT
    precision: dict
    findings: list
    named: dict  # the findings by name, for the text below the block


def dependence_finding(c: Crossover, symbol: str) -> Finding:
    d, late = c.dependence[AT], c.dependence[LATE]
    n0, n1 = c.sizes[0], c.sizes[-1]
    measured = (
        f"{symbol}({n1}) - {symbol}({n0}) = {d.spread:+.4f} +- {d.spread_err:.2g} (stat and "
        f"syst) at 100 N, one value for all sizes "
        f"{'rejected' if d.differ else 'accepted'} ({d.constancy.brief(2)}); "
        + (
            f"{d.z_text()} at 100 N and {late.z_text()} at 1000 N"
            if not d.power.rejected
            else d.z_text()
        )
    )
    if d.differ and late.constancy.rejected:
        return Finding(
            f"{symbol} depends on N",
            measured,
            SUPPORTED,
            "it rises with N at both times and with every interpolation; its form and "
            "large-N limit cannot be decided from three sizes",
        )
    return Finding(
        f"{symbol} depends on N",
        measured,
        CANNOT_DECIDE,
        "the sizes agree within stat + syst; N = 512 and a scene inside the bracket would decide",
    )


def verdicts(meas, datasets, precision) -> Verdicts:
    sizes = sorted(meas)
    pair = check_pairing(datasets)
    comp = crossover(meas, "compaction", "deficit", COMPACTION_LEVEL)
    mob = crossover(meas, "band mobility", "hamming", MOBILITY_LEVEL)
    scan = compaction_scan(meas)
    half = halfway_rule(meas)
    loc = localization(meas, comp)
    rel = relaxation(meas)
    small = small_t(meas)
    prec = precision_summary(precision)
    named = {}
    # the pairing
    seeds = sorted(pair.seeds.values())
    reason = next((r for r in pair.reasons.values() if r), "")
    named["pairing"] = Finding(
        "Sample i has the same initial field at every T (the paired design the earlier "
        "text assumed)",
        f"the scenes have seeds {seeds[0]} to {seeds[-1]}, jaxshear.analysis.pairing "
        f"refuses {sum(1 for r in pair.reasons.values() if r)} of "
        f'{len(pair.reasons)} scenes against T = 0 ("{reason}") and '
        f"{pair.same_initial} of {pair.compared} samples share their initial <rho> "
        "with T = 0",
        SUPPORTED if pair.paired else NOT_SUPPORTED,
        "every statistic here is unpaired; issue 28 reruns the scenes with one shared seed"
        if not pair.paired
        else "",
    )

    def crossover_finding(c: Crossover, symbol: str, what: str) -> Finding:
        ok = all(math.isfinite(x.value) for t in TIMES for x in c.at(t))
        shift_t, shift_v = c.time_shift(), c.variable_shift()
        (a, b), *_ = sorted(set(c.brackets.values()))
        return Finding(
            f"A {c.name} crossover: {what} crosses {c.level:g} between {c.bracket_text()}",
            f"{symbol} = {c.values(AT)} (value +- stat +- syst); at 1000 N it moves by "
            f"{pct(min(shift_t))} to {pct(max(shift_t))}, interpolated in T instead of log T "
            f"by {pct(min(shift_v), 0)} to {pct(max(shift_v), 0)}",
            SUPPORTED if ok else CANNOT_DECIDE,
            f"no scene lies between T = {a:g} and {b:g}: a scene at T = {math.sqrt(a * b):.2g} "
            "would test the interpolation",
        )

    named["compaction"] = crossover_finding(comp, "T_c", "1 - <rho>(100 N)")
    named["compaction_n"] = dependence_finding(comp, "T_c")
    named["mobility"] = crossover_finding(mob, "T_m", "d/N (window average at 100 N)")
    named["mobility_n"] = dependence_finding(mob, "T_m")
    # localization below the compaction crossover
    worst = loc.moving_below_tc
    hot = max(worst) if worst else None
    cold = max(loc.localized) if loc.localized else None
    named["localization"] = Finding(
        "The band stays localized below the compaction crossover (the earlier "
        '"localization survives below T*")',
        (
            f"at T = {hot:g} < T_c the band changes "
            f"{span([100 * x for x in loc.mobility[hot]], 0)} % of its columns every step "
            f"(d/N = {span(loc.mobility[hot])}), "
            if hot is not None
            else "at every T < T_c d/N < 0.5, "
        )
        + f"d/N < {MOBILITY_LEVEL:g} only at T <= {cold:g} (d/N <= "
        f"{max(loc.mobility[cold]):.3f}), below T_m",
        NOT_SUPPORTED if worst else SUPPORTED,
        "between T_m and T_c the field stays compacted while the band moves",
    )
    # the halfway rule
    old, old_late = half.by_time[AT], half.by_time[LATE]
    ref = half.reference[AT]
    fixed = comp.dependence[AT]
    old_dep = half.dependence[AT]
    moved = [b.value / a.value - 1 for a, b in zip(old, old_late, strict=True)]
    z_old = (old_dep.power.value("z"), math.hypot(old_dep.power.error("z"), old_dep.z_syst))
    z_new = (fixed.power.value("z"), math.hypot(fixed.power.error("z"), fixed.z_syst))
    named["halfway"] = Finding(
        f"The crossover grows with N, T*(N) = {'/'.join(f'{c.value:.3f}' for c in old)} ~ "
        f"N^({fmt(old_dep.power.value('z'), old_dep.power.error('z'), 2)}) "
        "(the earlier rule: halfway from the T = 0 value to 1/2)",
        f"its level comes from the T = 0 scene, 1 - <rho>(100 N) = "
        f"{span([r[0] for r in ref])}, still falling at 1000 N; at 1000 N T* moves by "
        f"{pct(min(moved))} to {pct(max(moved))}; the fixed level {COMPACTION_LEVEL:g} "
        f"gives z = {fmt(fixed.power.value('z'), fixed.power.error('z'), 2, fixed.z_syst)}"
        f" against {fmt(old_dep.power.value('z'), old_dep.power.error('z'), 2)}"
        f" ({abs(z_score(z_old, z_new)):.0f} combined errors apart)",
        NOT_SUPPORTED if abs(z_score(z_old, z_new)) > SIG else CANNOT_DECIDE,
        "replaced by the two crossovers above, whose criteria do not use T = 0",
    )
    # the slow relaxation

    def slope_span(temps):
        v = [rel.slopes[n][t][0] for n in sizes for t in temps]
        return f"{min(v):+.3f} to {max(v):+.3f}"

    mixed = "; ".join(
        f"at T = {t:g} s < 0 at N = "
        + ", ".join(str(n) for n in sizes if sig_word(*rel.slopes[n][t]) == "< 0")
        + " only"
        for t in rel.mixed
    )
    named["relaxation"] = Finding(
        f"The compaction still proceeds between t = 100 N and 1000 N at T <= "
        f"{max(rel.falling):g} and has stopped at T >= {min(rel.stopped):g}"
        if rel.falling and rel.stopped
        else "The compaction still proceeds between t = 100 N and 1000 N at low T",
        f"s = d ln(1 - <rho>) / d ln t = {slope_span(rel.falling)} at T = "
        f"{temps_text(rel.falling)} (< 0 by more than {SIG:g} standard errors at every N), "
        f"{slope_span(rel.stopped)} at T = {temps_text(rel.stopped)} (0 within errors)"
        + (f"; {mixed}" if mixed else ""),
        SUPPORTED
        if rel.falling and rel.stopped and max(rel.falling) < min(rel.stopped)
        else CANNOT_DECIDE,
    )
    # a small temperature and the compaction
    d = small.diffs
    un = [d[n][t] for n in sizes for t in small.unchanged]
    ch = [d[n][t] for n in sizes for t in small.diffs[sizes[0]] if t >= small.changed_from]
    named["small_t"] = (
        Finding(
            f"A temperature up to {max(small.unchanged):g} leaves the compaction at 1000 N as "
            "at T = 0",
            f"1 - <rho>(1000 N) minus its T = 0 value is {min(v[0] for v in un):+.4f} to "
            f"{max(v[0] for v in un):+.4f} (|z| <= {max(abs(v[2]) for v in un):.1f}, unpaired) "
            f"at T = {temps_text(small.unchanged)}, and {min(v[0] for v in ch):+.3f} or more "
            f"(z >= {min(v[2] for v in ch):.0f}) from T = {small.changed_from:g} on",
            SUPPORTED,
            f"a difference below {SIG:g} standard errors, {SIG * max(v[1] for v in un):.3f}, "
            "would not be seen",
        )
        if small.unchanged
        else Finding(
            "A small temperature leaves the compaction at 1000 N as at T = 0",
            "every temperature changes 1 - <rho>(1000 N) by more than 3 standard errors",
            NOT_SUPPORTED,
        )
    )
    named["precision"] = Finding(
        "float32 draws the Gibbs band without a detected bias",
        f"{prec['differ']} of {prec['draws']} draws differ from float64, and the mean "
        f"differences lie at most {prec['static_z']:.1f} (draws) and "
        f"{prec['dynamic_z']:.1f} (dynamics, {prec['comparisons']} comparisons) standard "
        "errors from 0",
        SUPPORTED if prec["dynamic_z"] <= SIG and prec["static_z"] <= SIG else NOT_SUPPORTED,
    )
    findings = list(named.values())
    return Verdicts(pair, comp, scan, mob, half, loc, rel, small, prec, findings, named)


# --- the README -------------------------------------------------------------------------------
def table(meas, key, digits=3):
    """Mean +- standard error over the samples of each scene, a row per size."""
    temps = sorted(next(iter(meas.values())))
    lines = ["| N | " + " | ".join(f"T = {t:g}" for t in temps) + " |"]
    lines.append("|" + "---|" * (len(temps) + 1))
    for n, rows in sorted(meas.items()):
        cells = [fmt(*mean_sem(rows[t][key]), digits) for t in temps]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines


def crossing_table(c: Crossover, symbol: str):
    head = (
        f"| N | t | {symbol} (value +- stat +- syst) | "
        + " | ".join(METHOD_NAMES[m] for m in METHODS)
        + " | linear in T | bracketing scenes | replicas without a crossing |"
    )
    lines = [head, "|" + "---|" * (len(METHODS) + 6)]
    for i, n in enumerate(c.sizes):
        for time in TIMES:
            x = c.at(time)[i]
            in_t = f"{c.in_t[time][i].value:.4f}" if time in c.in_t else "-"
            a, b = c.brackets[n] if time == AT else ("", "")
            lines.append(
                f"| {n} | {time:g} N | {fmt(x.value, x.stat, 4, x.syst)} | "
                + " | ".join(f"{x.methods[m]:.4f}" for m in METHODS)
                + f" | {in_t} | "
                + (f"T = {a:g}, {b:g}" if time == AT else "-")
                + f" | {x.failed} |"
            )
    return lines


def dependence_cells(d: SizeDependence) -> str:
    zs = ", ".join(f"{d.z_methods[m]:+.4f}" for m in METHODS)
    return (
        f"{d.spread:+.4f} +- {d.spread_err:.2g} | "
        f"{'rejected' if d.differ else 'accepted'} ({d.constancy.brief(2)}) | "
        f"{d.power.describe('z', 2)} | {zs}"
    )


def write_readme(runs, scenes, meas, v: Verdicts, gaps, precision, cost, timings, docs):
    temps = sorted(scenes)
    sizes = sorted(runs)
    s0 = scenes[0.0]
    comp, mob, half, loc, rel, small = (
        v.compaction,
        v.mobility,
        v.halfway,
        v.localization,
        v.relaxation,
        v.small_t,
    )
    lines = [
        "# The shear band at finite temperature",
        "",
        "Written by `experiments/temperature/analyze.py` from the committed results in",
        "`experiments/temperature/results/` with `jaxshear.analysis` (do not edit by hand).",
        "Issue 17; the verdicts redrawn for issue 26. The findings below and the tables after",
        "them are written from the same verdict objects.",
        "",
        findings_block(v.findings).rstrip("\n"),
        "",
        "## The runs",
        "",
        "At temperature T > 0 the band of every step is drawn from the Gibbs measure over the",
        "spanning directed paths, P(path) = exp(-E / T) / Z, E the path's summed density, with",
        "the paper's refresh dynamics otherwise ([model.md](../model.md#the-band-at-finite-"
        "temperature)); T = 0 is the paper's minimal band.",
        "",
        f"Square lattice, site disorder, uniform densities on [0, 1), {s0.arithmetic} "
        f"(the Gibbs weights in {s0.arithmetic}), N x N sites for N = "
        f"{', '.join(map(str, sizes))} ({', '.join(map(str, s0.samples))} samples), "
        f"t = 0 .. {LATE:g} N, one scene per temperature "
        f"(`experiments/temperature/temp_T*.toml`): T = {temps_text(temps)}. "
        "Observables: 1 - <rho>, the Hamming distance d between successive bands, the band "
        "density rho_SB, the band overlap q(t_w, t) for t_w = 1, 10, 100 N, the band's "
        "energy excess over the ground state of the same field, and the free energy per "
        "column -T ln Z / N.",
        "",
    ]
    pair = v.pairing
    seeds = ", ".join(f"T = {t:g}: {s}" for t, s in pair.seeds.items())
    rho0 = ", ".join(f"{r:.3f}" for r in pair.first_rho0.values())
    reasons = sorted(set(pair.reasons.values()))
    lines += [
        f"The scenes have their own seeds ({seeds}), so sample i starts from a different "
        f"initial field in each scene: sample 0 at N = {pair.first_size} has <rho>(0) = "
        f"{rho0} at T = {temps_text(temps)}, and {pair.same_initial} of {pair.compared} "
        "samples share their initial <rho> with the same sample at T = 0. "
        "`jaxshear.analysis.pairing` against the T = 0 scene: "
        + "; ".join(
            f'T = {t:g}: "{r}"' if r else f"T = {t:g}: paired" for t, r in pair.reasons.items()
        )
        + ". "
        + (
            "Every statistic across temperatures below is therefore unpaired: each "
            "scene's samples are resampled on their own in every bootstrap, and a "
            "difference between two temperatures carries the errors of both in quadrature. "
            "The paired design (one seed shared by every scene, so that sample i has the "
            "same initial field and stream of fresh densities at every T) is issue 28's "
            "rerun."
            if reasons != [""]
            else "The scenes are paired."
        ),
        "",
    ]
    total = sum(e["wall_s"] for e in timings if not e["smoke"] and e["scene"].startswith("temp_T"))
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
    _, _, aged_fit = gap_fit(gaps, "aged_100N")
    lines += [
        "",
        f"The temperatures run from T = {temps[1]:g}, {lo_gap / temps[1]:.0f} times below the "
        f"smallest median gap of a uniform field ({lo_gap:.3f}), to T = {temps[-1]:g}, "
        f"{temps[-1] / hi_gap:.2f} of the largest median gap of an aged field ({hi_gap:.2f}), "
        "about two points per decade. The aged gap grows with N: a weighted fit of "
        f"median gap ~ N^z gives {aged_fit.describe('z', 2)} (errors of the medians by a "
        f"bootstrap over the samples, {N_BOOT} replicas; three sizes, one degree of freedom).",
        "",
        "## What the temperature does",
        "",
        f"![observables against t/N at N = {FIG_N}](observables_N{FIG_N}.png)",
        "",
        "1 - <rho> at t = 100 N (mean +- standard error over the samples of each scene):",
        "",
        *table(meas, "deficit_100"),
        "",
        "1 - <rho> at t = 1000 N:",
        "",
        *table(meas, "deficit_1000"),
        "",
        "d/N, the Hamming distance between successive bands per column (the fraction of "
        "the columns where the band moves in one step), averaged over the window of steps "
        "that ends at t = 100 N:",
        "",
        *table(meas, "hamming_100"),
        "",
        "The same at t = 1000 N:",
        "",
        *table(meas, "hamming_1000"),
        "",
    ]
    lines += crossover_section(meas, comp, mob, half, v.scan, gaps, sizes)
    # localization
    cold = max(loc.localized) if loc.localized else None
    lines += [
        "## Localization below the compaction crossover",
        "",
        f"Rule: the band is localized at a temperature where d/N at t = 100 N is below "
        f"{MOBILITY_LEVEL:g} at every N (it keeps more than half of its columns from one "
        "step to the next), from the d/N table above. Per temperature, d/N at "
        f"N = {', '.join(map(str, sizes))}:",
        "",
        "| T | d/N at t = 100 N | below T_c at every N | localized |",
        "|---|---|---|---|",
    ]
    for t in temps:
        lines.append(
            f"| {t:g} | {' / '.join(f'{x:.3f}' for x in loc.mobility[t])} | "
            f"{'yes' if t == 0 or t in loc.below_tc else 'no'} | "
            f"{'yes' if t in loc.localized else 'no'} |"
        )
    lines += [
        "",
        f"Localized: T = {temps_text(loc.localized)}"
        + (f" (d/N <= {max(loc.mobility[cold]):.3f})" if cold is not None else "")
        + f". Below T_c ({span([c.value for c in comp.at(AT)])}) but not localized: "
        f"T = {temps_text(loc.moving_below_tc)}"
        + (
            ", where the band changes "
            f"{span([100 * x for x in loc.mobility[max(loc.moving_below_tc)]], 0)} % of its "
            "columns every step while 1 - <rho> stays below the level of the compaction "
            "crossover. "
            if loc.moving_below_tc
            else ". "
        )
        + 'The earlier verdict "the self-organised localization survives below T*" '
        f"is {v.named['localization'].verdict}: the compaction survives below T_c, the "
        f"localization of the band only below T_m ({span([c.value for c in mob.at(AT)])}).",
        "",
    ]
    # the slow relaxation
    lines += [
        "## The slow relaxation",
        "",
        "The late-time slope s = d ln(1 - <rho>) / d ln t between t = 100 N and 1000 N, per",
        "sample, mean +- standard error over the samples of one scene (a band that has",
        "reached its stationary state gives s = 0). Rule: s < 0 or > 0 when it differs",
        f"from 0 by more than {SIG:g} standard errors, else 0 within errors.",
        "",
        *table(meas, "slope"),
        "",
        "The same rule applied:",
        "",
        "| N | " + " | ".join(f"T = {t:g}" for t in temps) + " |",
        "|" + "---|" * (len(temps) + 1),
    ]
    for n in sizes:
        lines.append(f"| {n} | " + " | ".join(sig_word(*rel.slopes[n][t]) for t in temps) + " |")
    warm_t = [t for t in temps if t > 0]
    lines += [
        "",
        f"s < 0 at every N: T = {temps_text(rel.falling)}; 0 within errors at every N: "
        f"T = {temps_text(rel.stopped)}; < 0 at some sizes only: T = {temps_text(rel.mixed)}.",
        "",
        "Does a temperature change the compaction? 1 - <rho> at t = 1000 N minus its value",
        "at T = 0: the difference of the two scenes' means, with their standard errors in",
        "quadrature (unpaired: the scenes have their own seeds and initial fields), and that",
        "difference in standard errors:",
        "",
        "| N | " + " | ".join(f"T = {t:g}" for t in warm_t) + " |",
        "|" + "---|" * (len(warm_t) + 1),
    ]
    for n in sizes:
        cells = [
            f"{m:+.4f} +- {s:.4f} ({z:+.1f})" for m, s, z in (small.diffs[n][t] for t in warm_t)
        ]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    middles = sorted(
        {round(math.sqrt(a * b), 2) for c in (comp, mob) for a, b in c.brackets.values()}
    )
    lines += [
        "",
        f"Within {SIG:g} standard errors of T = 0 at every N: T = "
        f"{temps_text(small.unchanged)}; from T = {small.changed_from:g} on, 1 - <rho>(1000 N) "
        "lies above its T = 0 value at every N.",
        "",
        "## The other observables",
        "",
        "The band overlap q(10 N, 100 N), the fraction of the columns where the band at",
        "t = 100 N coincides with the band at t_w = 10 N:",
        "",
        *table(meas, "q_10_100"),
        "",
        "q(10 N, 100 N) is at most "
        f"{max(mean_of(meas, n, t, 'q_10_100') for n in sizes for t in temps):.3f} at every "
        "T and N, T = 0 included: after 90 N the band has left its position at t_w = 10 N "
        "at every temperature, so this overlap does not separate the temperatures.",
        "",
        "The band's energy excess over the ground state of the same field, per band cell,",
        "window average at t = 100 N (0 at T = 0 by construction):",
        "",
        *table(meas, "excess_100"),
        "",
        "The free energy per column -T ln Z / N, window average at t = 100 N (at T = 0 the",
        "ground state's energy per column, the band density):",
        "",
        *table(meas, "free_100", digits=4),
        "",
        "## What would decide the open questions",
        "",
        f"- The crossovers' values between the scenes: T_c lies between T = "
        f"{comp.bracket_text()[4:]} and T_m between T = {mob.bracket_text()[4:]}, with no "
        "scene inside; the three interpolations agree with each other only as far as they "
        "pass through the same points. Scenes at T = "
        f"{temps_text(middles)}"
        " (the geometric middles of the brackets) would measure both crossings directly.",
        "- The size dependence: "
        + "; ".join(
            f"{symbol} "
            + (
                "depends on N, and N = 512 would show whether it saturates"
                if c.dependence[AT].differ
                else "agrees between the sizes within stat + syst, and N = 512 with the "
                "scene inside its bracket (which removes most of the systematic) would decide it"
            )
            for c, symbol in ((comp, "T_c"), (mob, "T_m"))
        )
        + ".",
        "- Paired comparisons between temperatures (smaller errors on the differences): the "
        "scenes rerun with one shared seed (issue 28), checked with "
        "`jaxshear.analysis.require_paired` before any paired statistic.",
        "",
    ]
    lines += precision_section(precision, v.precision) + cost_section(cost)
    (docs / "README.md").write_text("\n".join(lines))


def crossover_section(meas, comp, mob, half, scan, gaps, sizes):
    lines = [
        "## Two crossovers",
        "",
        "A directed polymer in 1 + 1 dimensions has no phase transition at T > 0, so the",
        "question is a crossover. Two criteria, neither of which uses the T = 0 scene:",
        "",
        f"- the compaction: T_c is where 1 - <rho>, as a function of T, crosses the fixed "
        f"level {COMPACTION_LEVEL:g}, between the values of the T = 0 scene (at most "
        f"{max(mean_of(meas, n, 0.0, 'deficit_100') for n in sizes):.3f} at 100 N) "
        "and 1/2, the value when the band is a random walk independent of the field "
        "(T -> infinity: the refreshes then keep the field uniform);",
        f"- the band mobility: T_m is where d/N (window average) crosses {MOBILITY_LEVEL:g}: "
        "above it the band moves at more than half of its columns every step.",
        "",
        "Each crossing: the ensemble means of the scenes at T > 0 of one size, interpolated "
        "in log T: the value by the straight line between the two scenes that bracket the "
        "level, and two cubics through all the scenes (PCHIP and a not-a-knot spline); the "
        "systematic (syst) is half the range of the three. The statistical error (stat) is "
        f"the standard deviation of {N_BOOT} bootstrap replicas in which each scene's "
        f"samples are resampled on their own (seed {SEED}; the scenes are independent). "
        "The time of evaluation is a systematic of its own: each crossing at t = 100 N "
        "and 1000 N. The choice of variable is another: the linear interpolation in T "
        "instead of log T is listed beside (not in syst).",
        "",
        "![1 - <rho> and d/N at 100 N against T, and the crossovers against N](crossover.png)",
        "",
        f"### The compaction crossover T_c (1 - <rho> = {COMPACTION_LEVEL:g})",
        "",
        *crossing_table(comp, "T_c"),
        "",
    ]
    st, sv = comp.time_shift(), comp.variable_shift()
    lines += [
        f"From t = 100 N to 1000 N T_c moves by {pct(min(st))} to {pct(max(st))} (the "
        f"scenes that bracket it, T = {comp.bracket_text()[4:]}, have stopped compacting "
        "or nearly: see the slow relaxation); interpolated in T instead of log T it moves "
        f"by {pct(min(sv), 0)} to {pct(max(sv), 0)}, several times syst: between two scenes a "
        "factor "
        f"{max(b / a for a, b in comp.brackets.values()):.1f} apart in T the value rests on "
        "the interpolation.",
        "",
        "The threshold scan: T_c against the level, at 100 N and 1000 N (value +- stat +- "
        "syst), with the test that the sizes agree (stat and syst in quadrature) and the "
        "power law T_c ~ N^z (stat errors):",
        "",
        "| level | t | " + " | ".join(f"N = {n}" for n in sizes) + " | sizes' constancy | z |",
        "|" + "---|" * (len(sizes) + 4),
    ]
    for row in scan:
        for time in TIMES:
            d = row.dependence[time]
            lines.append(
                f"| {row.level:g} | {time:g} N | "
                + " | ".join(fmt(c.value, c.stat, 3, c.syst) for c in row.by_time[time])
                + f" | {'rejected' if d.differ else 'accepted'} ({d.constancy.brief(2)}) | "
                f"{d.power.describe('z', 2)} |"
            )
    low = [r for r in scan if r.level < COMPACTION_LEVEL]
    high = [r for r in scan if r.level >= COMPACTION_LEVEL]

    def shifts(rows):
        return [
            r.by_time[LATE][i].value / r.by_time[AT][i].value - 1
            for r in rows
            for i in range(len(sizes))
        ]

    low_brackets = sorted(
        {
            bracket(
                warm(meas, n), [mean_of(meas, n, t, "deficit_100") for t in warm(meas, n)], r.level
            )
            for r in low
            for n in sizes
        }
    )
    z_low = [r.dependence[AT].power.value("z") for r in low]
    rejected = [r.level for r in scan for t in TIMES if r.dependence[t].differ]
    lines += [
        "",
        f"Below the level {COMPACTION_LEVEL:g} the crossing falls between T = "
        + " or ".join(f"{a:g} and {b:g}" for a, b in low_brackets)
        + f", where the scene at T = {temps_text(sorted({a for a, _ in low_brackets}))} still "
        f"compacts: there T_c moves by up to {pct(max(shifts(low), key=abs), 0)} from 100 N "
        f"to 1000 N, and with the stat errors alone a power law in N gives z = "
        f"{min(z_low):+.3f} to {max(z_low):+.3f} at 100 N; from {COMPACTION_LEVEL:g} on it "
        f"moves by at most {pct(max(shifts(high), key=abs))}. "
        + (
            "The sizes agree within stat + syst at every level and both times (smallest "
            "p of the constancy test "
            f"{min(r.dependence[t].constancy.p_value for r in scan for t in TIMES):.2g})"
            if not rejected
            else f"The sizes differ beyond stat + syst at the levels {temps_text(rejected)}"
        )
        + f". The level {COMPACTION_LEVEL:g}, where both bracketing scenes have (nearly) "
        "stopped compacting, is the one quoted in the findings.",
        "",
        f"### The band-mobility crossover T_m (d/N = {MOBILITY_LEVEL:g})",
        "",
        *crossing_table(mob, "T_m"),
        "",
    ]
    st, sv = mob.time_shift(), mob.variable_shift()
    lines += [
        f"From t = 100 N to 1000 N T_m moves by {pct(min(st))} to {pct(max(st))} (d/N is "
        "stationary at the bracketing scenes); interpolated in T instead of log T it moves "
        f"by {pct(min(sv), 0)} to {pct(max(sv), 0)}. T_m lies below T_c at every N "
        f"({span([c.value for c in mob.at(AT)])} against "
        f"{span([c.value for c in comp.at(AT)])}): as T rises the band starts to move "
        "before the field loses its compaction.",
        "",
        "### Do the crossovers depend on N?",
        "",
        "The sizes are independent runs. Rule: a crossover depends on N when the chi^2 test "
        "that the sizes share one value, with each size's stat and syst in quadrature, "
        "rejects it (p < 0.003 or "
        "chi2/dof > 2); otherwise the N-dependence cannot be decided from these "
        "data. The power law T ~ N^z is fitted with the stat errors; z from each "
        "interpolation's values gives its systematic.",
        "",
        "| crossover | t | T(largest N) - T(smallest N) (stat and syst) | sizes' constancy "
        "| power law (stat errors) | z by linear, PCHIP, spline |",
        "|---|---|---|---|---|---|",
    ]
    for c, symbol in ((comp, "T_c"), (mob, "T_m"), (half, "T* (earlier rule)")):
        for time in TIMES:
            lines.append(
                f"| {symbol} | {time:g} N | " + dependence_cells(c.dependence[time]) + " |"
            )
    dc, dm = comp.dependence[AT], mob.dependence[AT]
    uni = [gaps[str(n)]["uniform"]["median"] for n in sizes]
    aged = [gaps[str(n)]["aged_100N"]["median"] for n in sizes]
    tc = [c.value for c in comp.at(AT)]
    tm = [c.value for c in mob.at(AT)]
    lines += [
        "",
        f"T_c: {dc.z_text()}; "
        + (
            "the sizes differ beyond stat + syst."
            if dc.differ
            else "the sizes agree within stat + syst: its N-dependence cannot be decided from "
            "these data."
        )
        + f" T_m: {dm.z_text()}; "
        + (
            f"the sizes differ beyond stat + syst (T_m = {', '.join(f'{x:.4f}' for x in tm)}; "
            f"T_m({sizes[-1]}) - T_m({sizes[0]}) = "
            + ", ".join(f"{dm.spread_methods[m]:+.4f}" for m in METHODS)
            + " by the linear, PCHIP and spline interpolations)."
            if dm.differ
            else "the sizes agree within stat + syst."
        ),
        "",
        "For scale (a comparison, not a test): T_c is "
        f"{min(a / b for a, b in zip(tc, uni, strict=True)):.2f} to "
        f"{max(a / b for a, b in zip(tc, uni, strict=True)):.2f} and T_m "
        f"{min(a / b for a, b in zip(tm, uni, strict=True)):.2f} to "
        f"{max(a / b for a, b in zip(tm, uni, strict=True)):.2f} times the median gap of a "
        "uniform field, while the median gap of the aged fields is "
        f"{min(g / a for a, g in zip(tc, aged, strict=True)):.0f} to "
        f"{max(g / a for a, g in zip(tc, aged, strict=True)):.0f} times T_c and grows with N: "
        "both crossovers are of the order of the gaps of a uniform field, not of the gap to "
        "a distant competing path in the aged field.",
        "",
        "### The rule these replace",
        "",
        "The earlier text put T*(N) where 1 - <rho>(100 N) rises halfway from its T = 0 "
        "value to 1/2, with a bootstrap that resampled the same samples at every "
        "temperature (the scenes do not share samples). Recomputed here with unpaired "
        "errors and the same interpolations:",
        "",
        "| N | t | 1 - <rho> at T = 0 | halfway level | T* (value +- stat +- syst) | "
        + " | ".join(METHOD_NAMES[m] for m in METHODS)
        + " |",
        "|" + "---|" * (len(METHODS) + 5),
    ]
    for i, n in enumerate(sizes):
        for time in TIMES:
            x = half.by_time[time][i]
            r = half.reference[time][i]
            lines.append(
                f"| {n} | {time:g} N | {fmt(*r, 4)} | {x.level:.4f} | "
                f"{fmt(x.value, x.stat, 4, x.syst)} | "
                + " | ".join(f"{x.methods[m]:.4f}" for m in METHODS)
                + " |"
            )
    moved = [
        b.value / a.value - 1 for a, b in zip(half.by_time[AT], half.by_time[LATE], strict=True)
    ]
    dh = half.dependence[AT]
    lines += [
        "",
        f"Its exponent, {dh.z_text()}, is the same with every interpolation, but it comes "
        "from the level: the T = 0 scene's 1 - <rho>(100 N) grows with N "
        f"({span([r[0] for r in half.reference[AT]])}) and is still falling at 1000 N (see "
        f"the slow relaxation), so that at 1000 N T* moves by {pct(min(moved))} to "
        f"{pct(max(moved))}; the same curves crossed at the fixed level "
        f"{COMPACTION_LEVEL:g} give {dc.z_text()}.",
        "",
    ]
    return lines


def precision_section(p, summary):
    st, q = p["statics"], summary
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
    lines += [
        "",
        f"Over all cases {q['differ']} of {q['draws']} draws ({q['differ'] / q['draws']:.1e}) "
        "differ between the modes. "
        f"In {q['same']} of the {q['cases']} cases every draw is the same band in both modes; "
        + (
            f"where they differ, the mean energy difference of the draws (float32 - float64) "
            f"is at most {q['static_z']:.1f} standard errors from 0. The largest relative "
            f"difference of log Z is {q['log_z_rel']:.1e}."
            if math.isfinite(q["static_z"])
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
    word = "no bias detected" if q["dynamic_z"] <= SIG else "a bias"
    lines += [
        "",
        f"Largest |mean difference| / standard error over these: {q['dynamic_z']:.1f} "
        f"({q['exact_zero']} of {q['comparisons']} differences are exactly 0): {word} (rule: "
        f"more than {SIG:g} standard errors; these differences are paired, as the two modes "
        "ran with one seed).",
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
def figures(runs, meas, v: Verdicts, docs):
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

    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(14, 4))
    sizes = sorted(meas)
    palette = plt.cm.plasma(np.linspace(0, 0.8, len(sizes)))
    for ax, c, key, ylabel in (
        (a1, v.compaction, "deficit_100", "1 - <rho> at t = 100 N"),
        (a2, v.mobility, "hamming_100", "d / N at t = 100 N (window average)"),
    ):
        for i, (n, color) in enumerate(zip(sizes, palette, strict=True)):
            temps = warm(meas, n)
            m = [mean_sem(meas[n][t][key]) for t in temps]
            ax.errorbar(
                temps,
                [x[0] for x in m],
                [x[1] for x in m],
                color=color,
                marker="o",
                label=f"N = {n}",
            )
            x = c.at(AT)[i]
            ax.axvspan(x.value - x.total, x.value + x.total, color=color, alpha=0.25)
        ax.axhline(c.level, color="k", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("T")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{c.name}: level {c.level:g} (band: stat and syst)", fontsize=9)
        ax.legend(fontsize=8)
    for c, symbol, marker, color in (
        (v.compaction, "T_c", "o", "C0"),
        (v.mobility, "T_m", "s", "C2"),
    ):
        for time, fill, shift in ((AT, "full", 0.97), (LATE, "none", 1.03)):
            xs = c.at(time)
            a3.errorbar(
                [n * shift for n in sizes],
                [x.value for x in xs],
                [x.total for x in xs],
                marker=marker,
                color=color,
                fillstyle=fill,
                ls="",
                capsize=3,
                label=f"{symbol} at {time:g} N",
            )
    a3.set_xscale("log")
    a3.minorticks_off()
    a3.set_xticks(sizes, [str(s) for s in sizes])
    a3.set_xlabel("N")
    a3.set_ylabel("crossover temperature")
    a3.set_title("error bars: stat and syst in quadrature", fontsize=9)
    a3.legend(fontsize=8)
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
    runs, scenes, datasets = load(args.results)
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
    meas = measure(runs)
    v = verdicts(meas, datasets, extra["precision"])
    write_readme(
        runs,
        scenes,
        meas,
        v,
        extra["gaps"],
        extra["precision"],
        extra["cost"],
        extra["timings"],
        docs,
    )
    if not args.no_figures:
        figures(runs, meas, v, docs)
    print(f"wrote {docs / 'README.md'}" + ("" if args.no_figures else " and figures"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
