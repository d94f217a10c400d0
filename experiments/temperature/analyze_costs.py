"""What the Gibbs band needs and costs: the energy gaps that set the range of
temperatures, float32 against float64, and the time of a step at T > 0, from the runs of
gaps.py, precision.py and cost.py (independent of the temperature scenes).

python experiments/temperature/analyze_costs.py               # docs/temperature/precision.md
python experiments/temperature/analyze_costs.py --docs DIR    # the page elsewhere

Every number on the page is computed here from ``results/gaps.json``,
``results/precision.json`` and ``results/cost.json``; the bootstrap seed is fixed, so the
page is reproduced byte for byte.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

import jaxshear
from jaxshear import analysis as A
from jaxshear.analysis.report import NOT_SUPPORTED, SUPPORTED

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
import scenes  # noqa: E402  (the shared helpers of the experiments)

N_BOOT = 400  # bootstrap replicas of a median gap
SEED = 26
SIG = 3.0  # "a bias" means more than SIG standard errors


def load(results: Path) -> dict:
    out = {}
    for name in ("gaps", "precision", "cost"):
        path = results / f"{name}.json"
        if not path.exists():
            raise SystemExit(f"no {path}: run experiments/temperature/{name}.py first")
        out[name] = json.loads(path.read_text())
    return out


def grid_temperatures(prefix: str = "paired") -> list[float]:
    """The temperatures T > 0 of the paired (or annealing) scenes (their scene files)."""
    temps = []
    for path in sorted(HERE.glob(f"{prefix}_T*.toml")):
        t = jaxshear.Scene.from_toml(path).temperature
        if t > 0:
            temps.append(t)
    return sorted(temps)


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


def gap_fit(gaps, kind):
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
    return ns, med, err, A.fit_power_law(np.array(ns, float), np.array(med), np.array(err))


def findings(data) -> list:
    q = precision_summary(data["precision"])
    ns, _, _, fit = gap_fit(data["gaps"], "aged_100N")
    return [
        A.Finding(
            "float32 draws the Gibbs band without a detected bias",
            f"{q['differ']} of {q['draws']} draws differ from float64, and the mean "
            f"differences lie at most {q['static_z']:.1f} (draws) and {q['dynamic_z']:.1f} "
            f"(dynamics, {q['comparisons']} paired comparisons) standard errors from 0",
            SUPPORTED if q["dynamic_z"] <= SIG and q["static_z"] <= SIG else NOT_SUPPORTED,
            f"rule: a bias is more than {SIG:g} standard errors; statistical errors only",
        ),
        A.Finding(
            "The energy gap to a distant competitor grows with N in the aged field",
            f"median gap ~ N^z at t = 100 N (T = 0), N = {', '.join(map(str, ns))}: "
            + (fit.quality() if fit.rejected else fit.describe("z", 2)),
            SUPPORTED
            if not fit.rejected and fit.value("z") - 3 * fit.error("z") > 0
            else A.CANNOT_DECIDE,
            "errors of the medians by a bootstrap over the samples; three sizes give one "
            "degree of freedom, so the form itself is barely tested",
        ),
    ]


def gaps_section(gaps) -> list[str]:
    sizes = sorted((k for k in gaps if k.isdigit()), key=int)
    lines = [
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
        u, a = gaps[n]["uniform"], gaps[n]["aged_100N"]
        lines.append(
            f"| {n} | {u['median']:.3f} ({u['quartiles'][0]:.3f}, {u['quartiles'][1]:.3f}) | "
            f"{a['median']:.2f} ({a['quartiles'][0]:.2f}, {a['quartiles'][1]:.2f}) |"
        )
    lo_gap = min(gaps[n]["uniform"]["median"] for n in sizes)
    hi_gap = max(gaps[n]["aged_100N"]["median"] for n in sizes)
    _, _, _, fit = gap_fit(gaps, "aged_100N")
    temps = grid_temperatures()
    cold = grid_temperatures("anneal")
    lines += [
        "",
        f"The paired scenes' temperatures ([README.md](README.md)) run from T = {temps[0]:g}, "
        f"{lo_gap / temps[0]:.1f} times below the smallest median gap of a uniform field "
        f"({lo_gap:.3f}), to T = {temps[-1]:g}, {temps[-1] / hi_gap:.2f} of the largest median "
        f"gap of an aged field ({hi_gap:.2f}); the annealing scenes go down to "
        f"T = {cold[0]:g}, {lo_gap / cold[0]:.0f} times below the smallest uniform gap. The "
        "aged gap grows with N: a weighted fit of median gap ~ N^z gives "
        + (fit.quality() if fit.rejected else fit.describe("z", 2))
        + f" (errors of the medians by a bootstrap over the samples, {N_BOOT} replicas; "
        "three sizes, one degree of freedom).",
        "",
    ]
    return lines


def precision_section(p) -> list[str]:
    st, q = p["statics"], precision_summary(p)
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
        cells = [str(round(st[f"{kind} T={t:g}"]["bands_differ"] * st[f"{kind} T={t:g}"]["draws"]))
                 for t in temps]  # fmt: skip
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
        f"ran with one seed; {q['comparisons']} comparisons, so one beyond {SIG:g} would be "
        "expected by chance with probability about "
        f"{1 - (1 - 0.0027) ** q['comparisons']:.0%}).",
        "",
    ]
    return lines


def cost_section(c) -> list[str]:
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
        f"{ratios('T=0.1 float32 + free_energy', 'T=0.1 float32')}. One run on a shared "
        "machine: ratios within a size are side by side, absolute times are not portable.",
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


def write_page(data, docs: Path) -> Path:
    lines = [
        "# The Gibbs band: temperature range, precision and cost",
        "",
        "Written by `experiments/temperature/analyze_costs.py` from "
        "`experiments/temperature/results/gaps.json`, `precision.json` and `cost.json` "
        "(the runs of `gaps.py`, `precision.py`, `cost.py`) with `jaxshear.analysis`. Do not "
        "edit by hand. The temperature study itself is [README.md](README.md).",
        "",
        A.findings_block(findings(data)),
        "",
    ]
    lines += gaps_section(data["gaps"])
    lines += precision_section(data["precision"])
    lines += cost_section(data["cost"])
    return scenes.write_page(docs, "precision.md", lines)


def main(argv=None) -> int:
    return scenes.page_main(
        __doc__,
        HERE / "results",
        ROOT / "docs" / "temperature",
        lambda results, docs: write_page(load(results), docs),
        argv,
    )


if __name__ == "__main__":
    sys.exit(main())
