"""Throughput of jaxshear against a plain NumPy implementation, timed side by side.

Prints a table and writes JSON. Throughput is in cell-updates per second: cells of the
lattice x samples x steps / seconds (compile time excluded and reported apart). Each
figure is the median of ``--repeats`` runs. This is a benchmark, not a test.

    python experiments/benchmark.py                  # N = 64, 128, 256; 1..256 samples
    python experiments/benchmark.py --sizes 64 --samples 1 16 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import jax
import numpy as np
from baselines import numpy_band, numpy_step  # experiments/ is on sys.path when run

import jaxshear


def check_numpy_baseline() -> None:
    rng = np.random.default_rng(0)
    field = rng.integers(0, 2**20, size=(33, 17, 5)).astype(np.int32)
    field[:, :, 0] = rng.integers(0, 2, size=(33, 17))  # tie-heavy sample
    rows, energy = numpy_band(field)
    for s in range(field.shape[2]):
        band = jaxshear.find_band(field[:, :, s], "square", "site")
        assert np.array_equal(rows[:, s], band.rows), "NumPy baseline disagrees with find_band"
        assert energy[s] == band.energy


def time_jaxshear(lattice, n, samples, steps, repeats, observables=tuple(jaxshear.OBSERVABLES)):
    kw = {
        "lattice": lattice,
        "disorder": "site",
        "size": n,
        "samples": samples,
        "steps": steps,
        "chunk": steps,
        "observables": observables,
    }
    t0 = time.perf_counter()
    jaxshear.simulate(**kw)
    first = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        jaxshear.simulate(seed=r + 1, **kw)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), first - statistics.median(times)


def time_numpy(n, samples, steps, repeats):
    rng = np.random.default_rng(1)
    times = []
    for _ in range(repeats):
        field = rng.integers(0, 2**20, size=(n, n, samples)).astype(np.int32)
        new = rng.integers(0, 2**20, size=(steps, n, samples)).astype(np.int32)
        t0 = time.perf_counter()
        for t in range(steps):
            numpy_step(field, new[t])
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[64, 128, 256])
    p.add_argument("--samples", type=int, nargs="+", default=[1, 16, 64, 256])
    p.add_argument("--lattices", nargs="+", default=["square"])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument(
        "--work",
        type=float,
        default=2e8,
        help="cell-updates per timed jaxshear run (sets the number of steps)",
    )
    p.add_argument("--numpy-work", type=float, default=1e7)
    p.add_argument("--json", default="benchmark.json")
    args = p.parse_args(argv)

    check_numpy_baseline()
    rows = []
    print(
        f"jaxshear {jaxshear.__version__}, JAX {jax.__version__}, {jax.default_backend()}, "
        f"{platform.processor() or platform.machine()}, devices {jax.device_count()}"
    )
    header = (
        f"{'lattice':8} {'N':>5} {'samples':>7} {'steps':>6} {'jaxshear/s':>11} "
        f"{'compile s':>9} {'numpy/s':>10} {'ratio':>7}"
    )
    print(header)
    for lattice in args.lattices:
        for n in args.sizes:
            for s in args.samples:
                cells = n * n // (2 if lattice == "tilted" else 1)
                steps = max(8, int(args.work / (cells * s)))
                wall, compile_s = time_jaxshear(lattice, n, s, steps, args.repeats)
                rate = cells * s * steps / wall
                np_rate = None
                if lattice == "square":
                    np_steps = max(1, int(args.numpy_work / (cells * s)))
                    np_rate = cells * s * np_steps / time_numpy(n, s, np_steps, args.repeats)
                row = {
                    "lattice": lattice,
                    "N": n,
                    "samples": s,
                    "steps": steps,
                    "cell_updates_per_s": rate,
                    "compile_s": compile_s,
                    "numpy_cell_updates_per_s": np_rate,
                    "ratio_vs_numpy": None if np_rate is None else rate / np_rate,
                }
                rows.append(row)
                np_txt = "" if np_rate is None else f"{np_rate:10.3g} {rate / np_rate:7.1f}"
                print(
                    f"{lattice:8} {n:5d} {s:7d} {steps:6d} {rate:11.3g} {compile_s:9.2f} {np_txt}",
                    flush=True,
                )
    print("\nOnly what a scene asks for: one observable against all three, same run")
    print(f"{'N':>5} {'samples':>7} {'observables':>40} {'cell-updates/s':>14} {'ratio':>6}")
    minimal = ("mean_density",)
    for n, samp in [(64, 16), (128, 16)]:
        steps = max(8, int(args.work / (n * n * samp)))
        rates = {}
        for obs in (tuple(jaxshear.OBSERVABLES), minimal):
            wall, _ = time_jaxshear("square", n, samp, steps, args.repeats, obs)
            rates[obs] = n * n * samp * steps / wall
        full = rates[tuple(jaxshear.OBSERVABLES)]
        for obs, rate in rates.items():
            print(f"{n:5d} {samp:7d} {','.join(obs):>40} {rate:14.3g} {rate / full:6.2f}")
            rows.append(
                {
                    "comparison": "scene observables",
                    "N": n,
                    "samples": samp,
                    "observables": list(obs),
                    "cell_updates_per_s": rate,
                }
            )
    meta = {
        "jaxshear": jaxshear.__version__,
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "devices": jax.device_count(),
        "machine": platform.machine(),
        "python": platform.python_version(),
    }
    Path(args.json).write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
