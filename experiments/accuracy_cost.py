"""What accuracy costs in time: arithmetic modes, samples, and sizes.

    python experiments/accuracy_cost.py            # about 10 minutes on 2 cores
    python experiments/accuracy_cost.py --quick    # a smaller version (the tests run it)

1. Arithmetic: exact fixed point with 8..32 bits, float32, float64, on the same random
   words (a mode with k bits uses the top k bits of each word). Against the exact 32-bit
   run: the fraction of steps whose band differs (by the ``band_hash`` diagnostic), the
   first step that differs, the largest |bias| of 1 - <rho>, d and rho_SB on the time
   grid in units of the combined standard error, <rho>'s monotonicity violations, and the
   throughput.
2. Statistics: the standard error of 1 - <rho> at t = 10 N and 100 N against the number
   of samples and the wall time; from it the cost of one more significant digit.
3. Size: the wall time of reaching t = 1000 N against N (expected ~ N^3), and the
   distance of each size from the largest at fixed t/N.

Writes docs/accuracy_cost.json and docs/accuracy_cost.png.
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

ROOT = Path(__file__).resolve().parent.parent
OBS = ("mean_density", "hamming_distance", "band_density")


RUN = ("samples", "steps", "seed")
GRID = ("linear_until", "points_per_decade")


def timed(**kw):
    """simulate of the model of ``kw``'s model keywords, with its samples, steps, seed and
    time grid; the compilation outside the timing. Returns (result, wall seconds)."""
    runs = {k: kw.pop(k) for k in RUN}
    record = jaxshear.Record(**{k: kw.pop(k) for k in GRID if k in kw})
    model = jaxshear.model(kw.pop("lattice"), kw.pop("disorder"), kw.pop("size"), **kw)
    short = {**runs, "steps": min(runs["steps"], 16)}
    jaxshear.simulate(model, record=record, **short)  # compile outside the timing
    t0 = time.perf_counter()
    res = jaxshear.simulate(model, record=record, **runs)
    return res, time.perf_counter() - t0


def arithmetic(n, samples, steps, seed=1):
    kw = {
        "lattice": "square",
        "disorder": "site",
        "size": n,
        "samples": samples,
        "steps": steps,
        "seed": seed,
        "linear_until": steps,
        "observables": (*OBS, "band_hash"),
    }
    ref, _ = timed(arithmetic="exact", bits=32, **kw)
    rows = []
    for mode, bits in [
        ("exact", 8),
        ("exact", 12),
        ("exact", 16),
        ("exact", 20),
        ("exact", 24),
        ("exact", 32),
        ("float32", 12),
        ("float32", 20),
        ("float32", 23),
        ("float64", 32),
    ]:
        res, _ = timed(arithmetic=mode, bits=bits, **kw)
        # throughput apart: the default grid, the three observables, no per-step records
        fast = {**kw, "observables": OBS, "linear_until": 10}
        _, wall = timed(arithmetic=mode, bits=bits, **fast)
        h, h0 = res.values["band_hash"][:, :-1], ref.values["band_hash"][:, :-1]
        differs = h != h0
        first = [int(np.argmax(d)) if d.any() else steps for d in differs]
        bias = {}
        for name in OBS:
            m, s = res.mean(name), res.sem(name)
            m0, s0 = ref.mean(name), ref.sem(name)
            with np.errstate(invalid="ignore", divide="ignore"):  # 0/0: identical runs
                z = np.abs(m - m0) / np.sqrt(s**2 + s0**2)
            bias[name] = float(np.nanmax(np.where(np.isfinite(z), z, np.nan)))
        viol = int(np.sum(np.diff(res.values["mean_density"], axis=1) < 0))
        rows.append(
            {
                "mode": mode,
                "bits": bits,
                "wall_s": wall,
                "cell_updates_per_s": n * n * samples * steps / wall,
                "fraction_steps_band_differs": float(differs.mean()),
                "first_difference_median_step": float(np.median(first)),
                "max_abs_bias_in_sem": bias,
                "monotonicity_violations": viol,
            }
        )
        print(
            f"{mode:8} {bits:2d} bits: {rows[-1]['cell_updates_per_s']:.3g}/s, band differs "
            f"at {differs.mean():.3f} of steps, first at step ~{np.median(first):.0f}, "
            f"max |bias|/SEM {max(bias.values()):.2f}, violations {viol}",
            flush=True,
        )
    return rows


def statistics(sizes, sample_counts, seed=2):
    rows = []
    for n in sizes:
        for s in sample_counts:
            res, wall = timed(
                lattice="square",
                disorder="site",
                size=n,
                samples=s,
                steps=100 * n,
                seed=seed,
                observables=("mean_density",),
                linear_until=0,
                points_per_decade=10,
            )
            entry = {"N": n, "samples": s, "wall_s": wall}
            for tn in (10, 100):
                k = (
                    int(np.flatnonzero(res.t == tn * n)[0])
                    if (res.t == tn * n).any()
                    else int(np.argmin(np.abs(res.t - tn * n)))
                )
                entry[f"one_minus_rho_t{tn}N"] = float(1 - res.mean("mean_density")[k])
                entry[f"sem_t{tn}N"] = float(res.sem("mean_density")[k])
            rows.append(entry)
            print(
                f"N={n} S={s}: SEM(1-<rho>) at 10N {entry['sem_t10N']:.2e}, at 100N "
                f"{entry['sem_t100N']:.2e}, {wall:.1f} s",
                flush=True,
            )
    return rows


def sizes_cost(sizes, samples, t_over_n, seed=3):
    rows, curves = [], {}
    for n in sizes:
        res, wall = timed(
            lattice="square",
            disorder="site",
            size=n,
            samples=samples,
            steps=t_over_n * n,
            seed=seed,
            observables=("mean_density",),
            linear_until=0,
            points_per_decade=10,
        )
        rows.append(
            {"N": n, "samples": samples, "wall_s": wall, "seconds_per_sample": wall / samples}
        )
        curves[n] = (res.t / n, 1 - res.mean("mean_density"), res.sem("mean_density"))
        print(f"N={n}: t={t_over_n}N for {samples} samples in {wall:.1f} s", flush=True)
    n_max = max(sizes)
    for row in rows:
        x, y, e = curves[row["N"]]
        x0, y0, e0 = curves[n_max]
        for tn in (10, 100, t_over_n):
            k, k0 = np.argmin(np.abs(x - tn)), np.argmin(np.abs(x0 - tn))
            row[f"diff_from_N{n_max}_at_{tn}N"] = float(y[k] - y0[k0])
            row[f"diff_sem_at_{tn}N"] = float(np.hypot(e[k], e0[k0]))
    logn = np.log([r["N"] for r in rows])
    logt = np.log([r["seconds_per_sample"] for r in rows])
    for i in range(1, len(rows)):  # local exponent between successive sizes
        rows[i]["local_exponent"] = float((logt[i] - logt[i - 1]) / (logn[i] - logn[i - 1]))
    slope = float(np.polyfit(logn[-3:], logt[-3:], 1)[0]) if len(rows) >= 3 else float("nan")
    return rows, slope


def figure(arith, stats, size_rows, slope, path):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    ax = axes[0]
    labels = [f"{r['mode']}\n{r['bits']}b" for r in arith]
    ax.bar(range(len(arith)), [r["cell_updates_per_s"] for r in arith], color="C0")
    ax2 = ax.twinx()
    ax2.plot(range(len(arith)), [r["fraction_steps_band_differs"] for r in arith], "C3o-")
    ax.set_xticks(range(len(arith)), labels, fontsize=7)
    ax.set_ylabel("cell-updates / s")
    ax2.set_ylabel("fraction of steps whose band differs from exact 32-bit", color="C3")
    ax.set_title("arithmetic: cost and agreement (same random words)", fontsize=9)
    ax = axes[1]
    for n in sorted({r["N"] for r in stats}):
        rs = [r for r in stats if r["N"] == n]
        ax.loglog(
            [r["wall_s"] for r in rs],
            [r["sem_t100N"] for r in rs],
            "o-",
            label=f"N = {n}, t = 100 N",
        )
        for r in rs:
            ax.annotate(str(r["samples"]), (r["wall_s"], r["sem_t100N"]), fontsize=6)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("standard error of 1 - <rho>")
    ax.set_title("statistics: error against cost (labels: samples)", fontsize=9)
    ax.legend(fontsize=7)
    ax = axes[2]
    ns = np.array([r["N"] for r in size_rows])
    ts = np.array([r["seconds_per_sample"] for r in size_rows])
    ax.loglog(ns, ts, "o-", label=f"measured (slope {slope:.2f} over the largest three)")
    ax.loglog(ns, ts[-1] * (ns / ns[-1]) ** 3, "k--", label="N^3")
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.minorticks_off()
    ax.set_xlabel("N")
    ax.set_ylabel("seconds per sample to t = 1000 N")
    ax.set_title("size: cost of t = 1000 N", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=ROOT / "docs")
    p.add_argument("--replot", action="store_true", help="redraw the figure from the JSON")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        d = json.loads((args.out / "accuracy_cost.json").read_text())
        figure(
            d["arithmetic"],
            d["statistics"],
            d["sizes"],
            d["size_cost_slope"],
            args.out / "accuracy_cost.png",
        )
        return 0
    if args.quick:
        arith = arithmetic(16, 4, 200)
        stats = statistics([16], [4, 16])
        size_rows, slope = sizes_cost([8, 12, 16], 4, 100)
    else:
        arith = arithmetic(64, 32, 6400)
        stats = statistics([32, 64, 128], [4, 16, 64, 256])
        size_rows, slope = sizes_cost([16, 32, 64, 128, 256], 16, 1000)
    result = {
        "arithmetic": arith,
        "statistics": stats,
        "sizes": size_rows,
        "size_cost_slope": slope,
        "devices": jaxshear.core.devices.cores(),
    }
    (args.out / "accuracy_cost.json").write_text(json.dumps(result, indent=1))
    figure(arith, stats, size_rows, slope, args.out / "accuracy_cost.png")
    print(f"size cost exponent (largest three sizes): {slope:.2f}")
    print(f"wrote {args.out / 'accuracy_cost.json'} and accuracy_cost.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
