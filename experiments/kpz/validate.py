"""Validate the engine against exact directed-polymer (KPZ) theory, at sizes brute force
cannot reach.

    python experiments/kpz/validate.py            # about 10 minutes on 2 cores
    python experiments/kpz/validate.py --quick    # small sizes (seconds)

1. Johansson: exponential last-passage percolation, point to point (TW-GUE) and point to
   line (2**(-2/3) TW-GOE), and geometric weights (exact in integers), on the tilted
   lattice (2n - 1 columns, row 0 to row 0, maximisation, W = 4n + 4: no path wraps).
2. KPZ exponents: the spread of the ground-state energy (~ L**(1/3)) and of the band's
   unwrapped displacement (~ L**(2/3)), uniform densities, free ends, W = 2L.
3. The energy per site (bond) of the free-ended uniform ground state on each lattice
   (W = L, periodic), extrapolated to infinite size with e(L) = e_inf + a L**(-2/3).

Writes docs/kpz.json, docs/kpz.png and docs/kpz.md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxshear

jaxshear.use_cpu_cores()

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxshear.analysis import bootstrap  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent.parent
GUE = (-1.7710868, 0.8131948)
GOE_SCALED = (-0.7601, 0.6380)


def moments(x):
    n, m, v = x.size, x.mean(), x.var(ddof=1)
    m4 = np.mean((x - m) ** 4)
    return m, np.sqrt(v / n), v, np.sqrt(max(m4 - v**2 * (n - 3) / (n - 1), 0) / n)


def fit(ns, values, errors, omega):
    """Weighted least squares a + b n**(-omega): (a, da, b)."""
    x = np.asarray(ns, dtype=float) ** (-omega)
    w = 1 / np.asarray(errors) ** 2
    design = np.stack([np.ones_like(x), x], axis=1)
    cov = np.linalg.inv(design.T @ (design * w[:, None]))
    a, b = cov @ design.T @ (w * np.asarray(values))
    return float(a), float(np.sqrt(cov[0, 0])), float(b)


def johansson(ns, samples, kind):
    rows = []
    for i, n in enumerate(ns):
        initial = (
            {"family": "geometric", "q": 0.5, "cap": 400}
            if kind == "geometric"
            else {"family": "exponential"}
        )
        t0 = time.perf_counter()
        g = jaxshear.ground_states(
            "tilted",
            "site",
            length=2 * n - 1,
            width=4 * n + 4,
            samples=samples,
            seed=100 + i,
            initial=initial,
            objective="max",
            start_row=0,
            end_row=None if kind == "line" else 0,
            bits=16,
        )
        wall = time.perf_counter() - t0
        e = g.energy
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
            e_inf, de, b = fit(lengths, per, err, 2 / 3)
            table.append(
                {
                    "lattice": lattice,
                    "disorder": disorder,
                    "lengths": list(lengths),
                    "per_cell": per,
                    "per_cell_sem": err,
                    "e_inf": e_inf,
                    "e_inf_err": de,
                    "a": b,
                }
            )
            print(f"{lattice} {disorder}: e_inf = {e_inf:.5f} +- {de:.5f}", flush=True)
    return table


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=ROOT / "docs")
    p.add_argument(
        "--report-only", action="store_true", help="rewrite kpz.md and kpz.png from kpz.json"
    )
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.report_only:
        result = json.loads((args.out / "kpz.json").read_text())
        figure(result, args.out / "kpz.png")
        (args.out / "kpz.md").write_text(report(result))
        print(f"wrote {args.out / 'kpz.md'} and kpz.png")
        return 0
    if args.quick:
        ns, s_tw, lengths, s_kpz, tl, ts = [8, 16], 500, [8, 16, 32], 200, [8, 16], [100, 100]
    else:
        ns, s_tw = [16, 32, 64, 128, 256], 10_000
        lengths, s_kpz = [16, 32, 64, 128, 256, 512], 2000
        tl, ts = [16, 32, 64, 128, 256, 512], [4000, 4000, 2000, 1000, 400, 200]
    t0 = time.perf_counter()
    result = {
        "point_to_point": johansson(ns, s_tw, "point"),
        "point_to_line": johansson(ns, s_tw, "line"),
        "geometric": johansson(ns, s_tw // 4, "geometric"),
        "kpz": kpz_exponents(lengths, s_kpz),
        "energy_table": energy_table(tl, ts),
    }
    result["wall_s"] = time.perf_counter() - t0
    for key, omega in (("point_to_point", 2 / 3), ("point_to_line", 1 / 3)):
        rows = result[key]
        a, da, _ = fit(ns, [r["chi_mean"] for r in rows], [r["chi_mean_sem"] for r in rows], omega)
        b, db, _ = fit(ns, [r["chi_var"] for r in rows], [r["chi_var_sem"] for r in rows], 2 / 3)
        result[f"{key}_extrapolated"] = {
            "mean": a,
            "mean_err": da,
            "var": b,
            "var_err": db,
            "omega_mean": omega,
        }
    rows = result["geometric"]
    g, dg, _ = fit(ns, [r["G_over_n"] for r in rows], [r["G_over_n_sem"] for r in rows], 2 / 3)
    result["geometric_extrapolated"] = {
        "G_over_n": g,
        "err": dg,
        "limit": 2 * np.sqrt(0.5) / (1 - np.sqrt(0.5)),
    }
    (args.out / "kpz.json").write_text(json.dumps(result, indent=1, default=float))
    figure(result, args.out / "kpz.png")
    (args.out / "kpz.md").write_text(report(result))
    print(f"wrote {args.out / 'kpz.json'}, kpz.md and kpz.png ({result['wall_s']:.0f} s)")
    return 0


def _pm(v, e, digits=4):
    return f"{v:.{digits}f} +- {e:.{digits}f}"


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
    out.append("")
    out.append(
        "Geometric weights (q = 1/2, exact integers; G/n -> 2 sqrt(q) / (1 - sqrt(q)) = "
        f"{g['limit']:.4f}): "
        + ", ".join(
            f"n = {r['n']}: {_pm(r['G_over_n'], r['G_over_n_sem'])}" for r in result["geometric"]
        )
        + f"; extrapolated (n^-2/3): {_pm(g['G_over_n'], g['err'])}, z = "
        f"{_z(g['G_over_n'], g['err'], g['limit'])}."
    )
    k = result["kpz"]
    out.append("")
    out.append(
        f"## KPZ exponents (square lattice, site disorder, uniform, free ends, W = 2L, "
        f"{k['samples']} samples per L)"
    )
    out.append("")
    out.append("| L | sd(energy) | sd(displacement) |")
    out.append("|---|---|---|")
    for L, se, sd in zip(k["lengths"], k["sd_energy"], k["sd_displacement"], strict=True):
        out.append(f"| {L} | {se:.4f} | {sd:.3f} |")
    out.append("")
    out.append(
        f"Log-log slopes over L = {k['lengths'][0]}..{k['lengths'][-1]}: energy "
        f"{_pm(k['energy_exponent'], k['energy_exponent_err'], 3)} (exact 1/3), "
        f"displacement {_pm(k['wandering_exponent'], k['wandering_exponent_err'], 3)} "
        "(exact 2/3)."
    )
    out.append("")
    out.append(
        "## Ground-state energy per cell, free ends, uniform [0, 1), W = L periodic "
        "(no closed form known)"
    )
    out.append("")
    out.append(
        "Fit e(L) = e_inf + a L^(-2/3) (the KPZ finite-size correction of the energy per "
        "cell) over every L, weighted by the standard errors; per cell = per site (L "
        "sites) or per bond (L - 1 bonds)."
    )
    out.append("")
    lengths = result["energy_table"][0]["lengths"]
    out.append(
        "| lattice | disorder | " + " | ".join(f"L = {L}" for L in lengths) + " | e_inf | a |"
    )
    out.append("|---|---|" + "---|" * len(lengths) + "---|---|")
    for row in result["energy_table"]:
        cells = " | ".join(
            f"{v:.5f} +- {e:.5f}" for v, e in zip(row["per_cell"], row["per_cell_sem"], strict=True)
        )
        out.append(
            f"| {row['lattice']} | {row['disorder']} | {cells} | "
            f"{_pm(row['e_inf'], row['e_inf_err'], 5)} | {row['a']:.3f} |"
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
