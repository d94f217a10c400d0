"""What float32 costs in accuracy at T > 0 (issue 17): float32 against float64 on the same
random words, for one field (the statics) and for whole runs (the dynamics).

    python experiments/temperature/precision.py            # -> results/precision.json
    python experiments/temperature/precision.py --out F

Statics: for fields of the 20-bit grid (exact in float32 and float64: the model's own
values), uniform ones and fields of the model aged to t = 100 N at T = 0, every
temperature of the scenes: ``sample_bands`` in float32 and in float64 with the same seed
(so the same uniforms, up to float32 keeping 24 of their 32 bits): how often a drawn band
differs, in how many columns, the mean energy difference of the draws (float32 minus
float64) with its standard error, and the relative difference of log Z.

Dynamics: ``simulate`` of the square-site model at N = 64 in float32 and in float64 with
the same seed (so the same initial field, refreshes and words) to t = 1000 N: the two grid
points between which a sample's bands first differ (band_hash; once they part the two
runs are different trajectories), and the difference of the ensemble means of the
observables at t = 100 N and 1000 N, sample by sample (paired), mean and standard error
(after the bands part, the two runs are different trajectories of the same dynamics, so
a bias would show as a mean difference beyond its error).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

import jaxshear
from jaxshear.analysis import value_at

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from gaps import aged_fields  # noqa: E402 (the same aged fields, the same seed)

TEMPS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
SIZES = (64, 128, 256)
FIELDS = 4  # fields per kind and size
DRAWS = 256  # draws per field
BITS = 20
SEED = 1703
DYN_N, DYN_SAMPLES, DYN_T = 64, 16, (0.1, 1.0)
OBS = ("mean_density", "band_density", "band_energy_excess", "free_energy")


def grid_fields(rng, n, count):
    """Uniform fields on the 20-bit grid: (m + 1/2) 2**-20."""
    return (rng.integers(0, 2**BITS, (count, n, n)) + 0.5) * 2.0**-BITS


def statics(rng):
    out = {}
    for n in SIZES:
        kinds = {"uniform": grid_fields(rng, n, FIELDS), "aged_100N": aged_fields(n, FIELDS)}
        for kind, fields in kinds.items():
            for t in TEMPS:
                differ, columns, de, dz = [], [], [], []
                for i, f in enumerate(fields):
                    a = jaxshear.sample_bands(
                        f, temperature=t, samples=DRAWS, seed=i, dtype="float32"
                    )
                    b = jaxshear.sample_bands(
                        f, temperature=t, samples=DRAWS, seed=i, dtype="float64"
                    )
                    neq = a.rows != b.rows
                    differ.append(np.any(neq, axis=1))
                    columns.append(np.mean(neq, axis=1))
                    e32 = np.sum(np.take_along_axis(f, a.rows.T, axis=1), axis=0)  # exact sums
                    e64 = np.sum(np.take_along_axis(f, b.rows.T, axis=1), axis=0)
                    de.append(e32 - e64)
                    dz.append(abs(a.log_z - b.log_z) / abs(b.log_z))
                de = np.concatenate(de)
                key = f"N={n} {kind} T={t:g}"
                out[key] = {
                    "bands_differ": float(np.mean(np.concatenate(differ))),
                    "columns_differ": float(np.mean(np.concatenate(columns))),
                    "energy_diff_mean": float(np.mean(de)),
                    "energy_diff_se": float(np.std(de, ddof=1) / math.sqrt(de.size)),
                    "log_z_rel_diff_max": float(np.max(dz)),
                    "draws": int(de.size),
                }
                v = out[key]
                print(
                    f"{key:26s} bands differ {v['bands_differ']:.4f}, columns "
                    f"{v['columns_differ']:.4f}, dE {v['energy_diff_mean']:+.2e} +- "
                    f"{v['energy_diff_se']:.1e}, |dlogZ|/logZ <= {v['log_z_rel_diff_max']:.1e}",
                    flush=True,
                )
    return out


def run(mode, t, steps, **kw):
    model = jaxshear.model("square", "site", DYN_N, temperature=t, arithmetic=mode, **kw)
    return jaxshear.simulate(model, samples=DYN_SAMPLES, steps=steps, seed=SEED)


def dynamics():
    out = {}
    for t in DYN_T:
        steps = 1000 * DYN_N
        obs = [*OBS, "band_hash"]
        runs = {m: run(m, t, steps, observables=obs) for m in ("float32", "float64")}
        same = runs["float32"].values["band_hash"] == runs["float64"].values["band_hash"]
        grid = runs["float32"].t
        # the bands part between the last grid point where they coincide and the next
        first = [
            [int(grid[np.argmin(s) - 1]), int(grid[np.argmin(s)])] if not s.all() else None
            for s in same
        ]
        bias = {}
        for name in OBS:
            for at in (100, 1000):
                per = {
                    m: np.array(
                        [
                            value_at(r.t, r.values[name][s], at * DYN_N)[0]
                            for s in range(DYN_SAMPLES)
                        ]
                    )
                    for m, r in runs.items()
                }
                diff = per["float32"] - per["float64"]  # paired: sample i of both runs
                mean = float(np.mean(diff))
                se = float(np.std(diff, ddof=1) / math.sqrt(diff.size))
                bias[f"{name} t={at}N"] = {
                    "float32": [float(v) for v in per["float32"]],
                    "float64": [float(v) for v in per["float64"]],
                    "diff": mean,
                    "se": se,
                    "z": mean / se if se > 0 else float("nan"),
                }
        out[f"T={t:g}"] = {"bands_part_between": first, "bias": bias}
        print(f"T = {t:g}: the bands part between the grid points {first}", flush=True)
        for k, v in bias.items():
            print(
                f"  {k:28s} float32 - float64 = {v['diff']:+.2e} +- {v['se']:.1e} (z {v['z']:+.2f})"
            )
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE / "results" / "precision.json")
    args = p.parse_args(argv)
    rng = np.random.default_rng(SEED)
    report = {"statics": statics(rng), "dynamics": dynamics()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(report, indent=1) + "\n")
    tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
