"""Validate the engine against exact directed-polymer (KPZ) theory, at sizes brute force
cannot reach.

    python experiments/kpz/validate.py            # about 10 minutes on 2 cores, into docs/
    python experiments/kpz/validate.py --quick    # small sizes (10-20 s), into out/smoke/kpz/

1. Johansson: exponential last-passage percolation, point to point (TW-GUE) and point to
   line (2**(-2/3) TW-GOE), and geometric weights (exact in integers), on the tilted
   lattice (2n - 1 columns, row 0 to row 0, maximisation, W = 4n + 4: no path wraps).
2. KPZ exponents: the spread of the ground-state energy (~ L**(1/3)) and of the band's
   unwrapped displacement (~ L**(2/3)), uniform densities, free ends, W = 2L.
3. The energy per site (bond) of the free-ended uniform ground state on each lattice
   (W = L, periodic), extrapolated to infinite size with e(L) = e_inf + a L**(-2/3)
   + b / L.

Writes docs/kpz.json, docs/kpz.png and docs/kpz.md (or into --out). The quick run (one
size per section, two for the exponents: a check that every section runs, not a
validation) writes into out/smoke/kpz/ at the repository's root (git-ignored) or the
folder given by --out, never into docs/: it refuses that.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jaxshear

jaxshear.use_cpu_cores()

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxshear.analysis import bootstrap, fit_linear, lpp_energies, moments  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from scenes import refuse, scratch_output, shown  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent.parent
GUE = (-1.7710868, 0.8131948)
GOE_SCALED = (-0.7601, 0.6380)


def fit(ns, values, errors, omegas, smallest=0):
    """Weighted least squares a + sum_i b_i n**(-omega_i) over n >= smallest:
    {"a", "a_err", "b" (list), "chi2", "dof", "omegas", "smallest"}."""
    ns = np.asarray(ns, dtype=float)
    keep = ns >= smallest
    x, y = ns[keep], np.asarray(values, dtype=float)[keep]
    w = 1 / np.asarray(errors, dtype=float)[keep] ** 2
    if x.size <= len(omegas):  # too few sizes (the quick run): no fit
        nan = float("nan")
        return {
            "a": nan,
            "a_err": nan,
            "b": [],
            "chi2": nan,
            "dof": 0,
            "omegas": list(omegas),
            "smallest": int(smallest),
        }
    design = np.stack([np.ones_like(x)] + [x ** (-o) for o in omegas], axis=1)
    f = fit_linear(design, y, 1 / np.sqrt(w), ["a"] + [f"b{i}" for i in range(len(omegas))])
    return {
        "a": float(f.params[0]),
        "a_err": float(f.plain_errors[0]),
        "b": [float(v) for v in f.params[1:]],
        "chi2": f.chi2,
        "dof": f.dof,
        "omegas": [float(o) for o in omegas],
        "smallest": int(smallest),
    }


def derive(result) -> None:
    """The extrapolations and slopes, from the measured sections (in place)."""
    for key, omega in (("point_to_point", 2 / 3), ("point_to_line", 1 / 3)):
        rows = result[key]
        ns = [r["n"] for r in rows]
        m = fit(ns, [r["chi_mean"] for r in rows], [r["chi_mean_sem"] for r in rows], [omega])
        v = fit(ns, [r["chi_var"] for r in rows], [r["chi_var_sem"] for r in rows], [2 / 3])
        result[f"{key}_extrapolated"] = {
            "mean": m["a"],
            "mean_err": m["a_err"],
            "mean_chi2": m["chi2"],
            "var": v["a"],
            "var_err": v["a_err"],
            "var_chi2": v["chi2"],
            "dof": m["dof"],
            "omega_mean": omega,
        }
    rows = result["geometric"]
    args = (
        [r["n"] for r in rows],
        [r["G_over_n"] for r in rows],
        [r["G_over_n_sem"] for r in rows],
    )
    result["geometric_extrapolated"] = {
        "limit": 2 * np.sqrt(0.5) / (1 - np.sqrt(0.5)),
        "one_term": fit(*args, [2 / 3]),
        "two_terms": fit(*args, [2 / 3, 1]),
    }
    for row in result["energy_table"]:
        args = (row["lengths"], row["per_cell"], row["per_cell_sem"])
        row["two_terms"] = fit(*args, [2 / 3, 1], smallest=32)
        row["one_term_all"] = fit(*args, [2 / 3])
        row["one_term_large"] = fit(*args, [2 / 3], smallest=128)
        row["e_inf"], row["e_inf_err"] = row["two_terms"]["a"], row["two_terms"]["a_err"]
        row["e_inf_systematic"] = abs(row["two_terms"]["a"] - row["one_term_large"]["a"])
    k = result["kpz"]
    lengths = np.asarray(k["lengths"], dtype=float)
    for key in ("sd_energy", "sd_displacement"):
        k[f"local_{key}"] = list(np.diff(np.log(k[key])) / np.diff(np.log(lengths)))
    # the standard error of a local slope, from that of a standard deviation estimated
    # from n samples (about sd / sqrt(2 n) for a near-Gaussian law), for independent sizes
    k["local_slope_err"] = float(1 / np.sqrt(k["samples"]) / np.log(lengths[1] / lengths[0]))


def johansson(ns, samples, kind):
    rows = []
    for i, n in enumerate(ns):
        initial = (
            {"family": "geometric", "q": 0.5, "cap": 400}
            if kind == "geometric"
            else {"family": "exponential"}
        )
        t0 = time.perf_counter()
        e = lpp_energies(
            n, samples, seed=100 + i, initial=initial, end_row=None if kind == "line" else 0
        )
        wall = time.perf_counter() - t0
        chi = (e - 4 * n) / (2 ** (4 / 3) * n ** (1 / 3))
        m, dm, v, dv = moments(chi)
        rows.append(
            {
                "n": n,
                "samples": samples,
                "G_over_n": float(e.mean() / n),
                "G_over_n_sem": float(e.std(ddof=1) / np.sqrt(e.size) / n),
                "chi_mean": float(m),
                "chi_mean_sem": float(dm),
                "chi_var": float(v),
                "chi_var_sem": float(dv),
                "wall_s": wall,
            }
        )
        print(
            f"{kind:9} n={n:4d}: G/n {e.mean() / n:.4f}, chi mean {m:.4f} +- {dm:.4f}, "
            f"var {v:.4f} +- {dv:.4f} ({wall:.1f} s)",
            flush=True,
        )
    return rows


def kpz_exponents(lengths, samples):
    rows = []
    for i, length in enumerate(lengths):
        g = jaxshear.ground_states(
            "square", "site", length=length, width=2 * length, samples=samples, seed=200 + i
        )
        rows.append({"L": length, "energy": g.energy, "displacement": g.displacement})
        print(
            f"KPZ L={length}: sd(E) {g.energy.std(ddof=1):.4f}, sd(dy) "
            f"{g.displacement.std(ddof=1):.3f}",
            flush=True,
        )

    def slope(key):
        def stat(idx):
            sds = [np.std(r[key][idx], ddof=1) for r in rows]
            return np.polyfit(np.log(lengths), np.log(sds), 1)[0]

        n = min(r[key].size for r in rows)
        return bootstrap(np.arange(n), stat, n_boot=300)[:2]

    out = {
        "lengths": list(lengths),
        "samples": samples,
        "sd_energy": [float(np.std(r["energy"], ddof=1)) for r in rows],
        "sd_displacement": [float(np.std(r["displacement"], ddof=1)) for r in rows],
    }
    out["energy_exponent"], out["energy_exponent_err"] = slope("energy")
    out["wandering_exponent"], out["wandering_exponent_err"] = slope("displacement")
    return out


def energy_table(lengths, samples):
    table = []
    for lattice in ("square", "tilted"):
        for disorder in ("site", "bond"):
            per, err = [], []
            for i, length in enumerate(lengths):
                g = jaxshear.ground_states(
                    lattice, disorder, length=length, width=length, samples=samples[i], seed=300 + i
                )
                cells = length - 1 if disorder == "bond" else length
                per.append(float(g.energy.mean() / cells))
                err.append(float(g.energy.std(ddof=1) / np.sqrt(g.energy.size) / cells))
            table.append(
                {
                    "lattice": lattice,
                    "disorder": disorder,
                    "lengths": list(lengths),
                    "per_cell": per,
                    "per_cell_sem": err,
                }
            )
            print(f"{lattice} {disorder}: per cell {per}", flush=True)
    return table


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes, into scratch")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: docs/; with --quick, out/smoke/kpz/ at the "
        "repository's root)",
    )
    p.add_argument(
        "--report-only", action="store_true", help="rewrite kpz.md and kpz.png from kpz.json"
    )
    args = p.parse_args(argv)
    if args.quick:
        args.out = scratch_output(args.out, "kpz", "--quick")
    elif args.out is None:
        args.out = ROOT / "docs"
    args.out.mkdir(parents=True, exist_ok=True)
    if args.report_only:
        if not (args.out / "kpz.json").exists():
            refuse(f"--report-only: no {shown(args.out / 'kpz.json')}: run without it first")
        result = json.loads((args.out / "kpz.json").read_text())
        derive(result)
        (args.out / "kpz.json").write_text(json.dumps(result, indent=1, default=float))
        figure(result, args.out / "kpz.png")
        (args.out / "kpz.md").write_text(report(result))
        print(f"wrote {args.out / 'kpz.md'} and kpz.png")
        return 0
    if args.quick:
        # every distinct shape costs a compilation (a second or two), samples almost nothing
        ns, s_tw, lengths, s_kpz, tl, ts = [8], 400, [8, 16], 200, [8], [100]
    else:
        ns, s_tw = [16, 32, 64, 128, 256], 10_000
        lengths, s_kpz = [16, 32, 64, 128, 256, 512], 2000
        tl, ts = [16, 32, 64, 128, 256, 512], [4000, 4000, 2000, 1000, 400, 200]
    # every finished section is kept in kpz-sections.json, so that a killed run resumes
    config = {"ns": ns, "s_tw": s_tw, "lengths": lengths, "s_kpz": s_kpz, "tl": tl, "ts": ts}
    parts_path = args.out / "kpz-sections.json"
    parts = json.loads(parts_path.read_text()) if parts_path.exists() else {}
    if parts.get("config") != config:
        parts = {"config": config, "wall_s": 0.0}
    sections = {
        "point_to_point": lambda: johansson(ns, s_tw, "point"),
        "point_to_line": lambda: johansson(ns, s_tw, "line"),
        "geometric": lambda: johansson(ns, s_tw // 4, "geometric"),
        "kpz": lambda: kpz_exponents(lengths, s_kpz),
        "energy_table": lambda: energy_table(tl, ts),
    }
    result = {}
    for key, compute in sections.items():
        if key in parts:
            print(f"{key}: kept from {parts_path.name}", flush=True)
        else:
            t0 = time.perf_counter()
            parts[key] = compute()
            parts["wall_s"] += time.perf_counter() - t0
            tmp = parts_path.with_suffix(".tmp")
            tmp.write_text(json.dumps(parts, indent=1, default=float))
            tmp.replace(parts_path)
        result[key] = parts[key]
    result["wall_s"] = parts["wall_s"]
    derive(result)
    (args.out / "kpz.json").write_text(json.dumps(result, indent=1, default=float))
    figure(result, args.out / "kpz.png")
    (args.out / "kpz.md").write_text(report(result))
    print(f"wrote {args.out / 'kpz.json'}, kpz.md and kpz.png ({result['wall_s']:.0f} s)")
    return 0


def _pm(v, e, digits=4):
    return f"{v:.{digits}f} +- {e:.{digits}f}"


def _worst(values, ref, err):
    """The largest distance of values from ref, in units of err (NaN if none)."""
    return max([abs(v - ref) for v in values] or [np.nan]) / err


def _z(v, e, ref):
    return f"{(v - ref) / e:+.1f}"


def report(result) -> str:
    """The markdown summary of a validation run (docs/kpz.md)."""
    out = ["# jaxshear against exact directed-polymer theory", ""]
    out.append(
        "Written by `python experiments/kpz/validate.py` "
        f"({result['wall_s'] / 60:.1f} min on this machine). Errors are one standard error "
        "(sample spread; bootstrap over samples for the fitted exponents); z is the "
        "distance from the exact value in standard errors."
    )
    out.append("")
    out.append(
        "## Johansson: last-passage percolation on the tilted lattice (2n - 1 columns, "
        "row 0 to row 0 or free end, maximisation, W = 4n + 4)"
    )
    out.append("")
    out.append(
        "chi = (G - 4n) / (2^(4/3) n^(1/3)); exact limits: point to point TW-GUE (mean "
        f"{GUE[0]}, variance {GUE[1]}), point to line 2^(-2/3) TW-GOE (mean "
        f"{GOE_SCALED[0]}, variance {GOE_SCALED[1]}) (Bornemann 2010)."
    )
    out.append("")
    out.append("| ends | n | samples | G / n | mean chi | var chi |")
    out.append("|---|---|---|---|---|---|")
    for key, label in (("point_to_point", "point to point"), ("point_to_line", "point to line")):
        for r in result[key]:
            out.append(
                f"| {label} | {r['n']} | {r['samples']} | "
                f"{_pm(r['G_over_n'], r['G_over_n_sem'])} | "
                f"{_pm(r['chi_mean'], r['chi_mean_sem'])} | {_pm(r['chi_var'], r['chi_var_sem'])} |"
            )
    out.append("")
    out.append(
        "Extrapolated with a leading finite-size correction, a + b n^-omega (weighted "
        "least squares): omega = 2/3 for the point-to-point moments and the variances, "
        "1/3 for the point-to-line mean (an O(1) shift of G, which shows as n^(-1/3) in "
        "chi); these are the forms that describe the data at n = 16..256, and the "
        "tests use the same ones:"
    )
    out.append("")
    out.append("| ends | mean (exact) | z | variance (exact) | z |")
    out.append("|---|---|---|---|---|")
    for key, label, ref in (
        ("point_to_point", "point to point", GUE),
        ("point_to_line", "point to line", GOE_SCALED),
    ):
        x = result[f"{key}_extrapolated"]
        out.append(
            f"| {label} | {_pm(x['mean'], x['mean_err'])} ({ref[0]}) | "
            f"{_z(x['mean'], x['mean_err'], ref[0])} | {_pm(x['var'], x['var_err'])} "
            f"({ref[1]}) | {_z(x['var'], x['var_err'], ref[1])} |"
        )
    g = result["geometric_extrapolated"]
    one, two = g["one_term"], g["two_terms"]
    out.append("")
    out.append(
        "Geometric weights (q = 1/2, exact integers; G/n -> 2 sqrt(q) / (1 - sqrt(q)) = "
        f"{g['limit']:.4f}): "
        + ", ".join(
            f"n = {r['n']}: {_pm(r['G_over_n'], r['G_over_n_sem'])}" for r in result["geometric"]
        )
        + f". Extrapolated with a + b n^-2/3 + c n^-1: {_pm(two['a'], two['a_err'])}, z = "
        f"{_z(two['a'], two['a_err'], g['limit'])} (chi2 {two['chi2']:.1f} for {two['dof']} "
        f"degrees of freedom); with a + b n^-2/3 alone: {_pm(one['a'], one['a_err'])}, z = "
        f"{_z(one['a'], one['a_err'], g['limit'])} (chi2 {one['chi2']:.1f} for {one['dof']}): "
        "at this precision the n^-1 term is needed."
    )
    k = result["kpz"]
    out.append("")
    out.append(
        f"## KPZ exponents (square lattice, site disorder, uniform, free ends, W = 2L, "
        f"{k['samples']} samples per L)"
    )
    out.append("")
    out.append("| L | sd(energy) | local slope to the next L | sd(displacement) | local slope |")
    out.append("|---|---|---|---|---|")
    for i, (L, se, sd) in enumerate(
        zip(k["lengths"], k["sd_energy"], k["sd_displacement"], strict=True)
    ):
        last = i == len(k["lengths"]) - 1
        a = "" if last else f"{k['local_sd_energy'][i]:.3f}"
        b = "" if last else f"{k['local_sd_displacement'][i]:.3f}"
        out.append(f"| {L} | {se:.4f} | {a} | {sd:.3f} | {b} |")
    out.append("")
    out.append(
        f"Each local slope has a standard error of about {k['local_slope_err']:.3f} (that of "
        "a ratio of two standard deviations, each from independent samples). One power law "
        f"over L = {k['lengths'][0]}..{k['lengths'][-1]} (bootstrap over samples): energy "
        f"{_pm(k['energy_exponent'], k['energy_exponent_err'], 3)} (exact 1/3), "
        f"displacement {_pm(k['wandering_exponent'], k['wandering_exponent_err'], 3)} "
        f"(exact 2/3): {_z(k['energy_exponent'], k['energy_exponent_err'], 1 / 3)} and "
        f"{_z(k['wandering_exponent'], k['wandering_exponent_err'], 2 / 3)} errors from the "
        "exact values, because the small lengths carry finite-size corrections. The local "
        "slopes from L = 64 on lie within "
        f"{_worst(k['local_sd_energy'][2:], 1 / 3, k['local_slope_err']):.1f} (energy) and "
        f"{_worst(k['local_sd_displacement'][2:], 2 / 3, k['local_slope_err']):.1f}"
        " (displacement) of their errors of the exact exponents."
    )
    out.append("")
    out.append(
        "## Ground-state energy per cell, free ends, uniform [0, 1), W = L periodic "
        "(no closed form known)"
    )
    out.append("")
    chis = [row["one_term_all"]["chi2"] for row in result["energy_table"]]
    out.append(
        "Per cell = per site (L sites) or per bond (L - 1 bonds). The energy per cell "
        "rises slowly with L at large L (after a fall at small L on some lattices), and one "
        "correction term does not describe it: e_inf + a L^-2/3 over every L has chi2 "
        f"{min(chis):.0f} to {max(chis):.0f} for {result['energy_table'][0]['one_term_all']['dof']}"
        " degrees of freedom. e_inf is fitted with e(L) = e_inf + a L^-2/3 + b L^-1 over "
        "L >= 32 (weighted least squares, statistical error); the systematic error is the "
        "difference from e_inf + a L^-2/3 over L >= 128."
    )
    out.append("")
    lengths = result["energy_table"][0]["lengths"]
    out.append(
        "| lattice | disorder | "
        + " | ".join(f"L = {L}" for L in lengths)
        + " | e_inf (stat) | systematic | chi2 / dof |"
    )
    out.append("|---|---|" + "---|" * len(lengths) + "---|---|---|")
    for row in result["energy_table"]:
        cells = " | ".join(
            f"{v:.5f} +- {e:.5f}" for v, e in zip(row["per_cell"], row["per_cell_sem"], strict=True)
        )
        two = row["two_terms"]
        out.append(
            f"| {row['lattice']} | {row['disorder']} | {cells} | "
            f"{_pm(row['e_inf'], row['e_inf_err'], 5)} | {row['e_inf_systematic']:.5f} | "
            f"{two['chi2']:.1f} / {two['dof']} |"
        )
    return "\n".join(out) + "\n"


def figure(result, path):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    ax = axes[0]
    for key, (m_inf, _var_inf), label in (
        ("point_to_point", GUE, "point to point (GUE)"),
        ("point_to_line", GOE_SCALED, "point to line (GOE)"),
    ):
        rows = result[key]
        n = np.array([r["n"] for r in rows], dtype=float)
        ax.errorbar(
            n,
            [r["chi_mean"] for r in rows],
            [r["chi_mean_sem"] for r in rows],
            marker="o",
            label=f"mean, {label}",
        )
        ax.axhline(m_inf, ls="--", lw=0.8, color="k")
    ax.set_xscale("log")
    ns = [r["n"] for r in result["point_to_point"]]
    ax.set_xticks(ns, [str(n) for n in ns], minor=False)
    ax.set_xticks([], minor=True)
    ax.set_xlabel("n")
    ax.set_ylabel("mean of (G - 4n) / (2^{4/3} n^{1/3})")
    ax.legend(fontsize=7)
    ax = axes[1]
    k = result["kpz"]
    ax.loglog(
        k["lengths"],
        k["sd_energy"],
        "o-",
        label=f"sd(E): exponent {k['energy_exponent']:.3f} +- {k['energy_exponent_err']:.3f} (1/3)",
    )
    ax.loglog(
        k["lengths"],
        k["sd_displacement"],
        "s-",
        label=f"sd(displacement): {k['wandering_exponent']:.3f} +- "
        f"{k['wandering_exponent_err']:.3f} (2/3)",
    )
    ax.set_xticks(k["lengths"], [str(v) for v in k["lengths"]], minor=False)
    ax.set_xticks([], minor=True)
    ax.set_xlabel("L")
    ax.legend(fontsize=7)
    ax = axes[2]
    for row in result["energy_table"]:
        x = np.asarray(row["lengths"], dtype=float) ** (-2 / 3)
        ax.errorbar(
            x,
            row["per_cell"],
            row["per_cell_sem"],
            marker="o",
            label=f"{row['lattice']} {row['disorder']}: {row['e_inf']:.4f}",
        )
    ax.set_xlabel("L^{-2/3}")
    ax.set_ylabel("ground-state energy per cell")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
