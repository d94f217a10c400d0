"""What the Gibbs band costs (issue 17): the CPU time per step of a compiled chunk of the
square-site model at T = 0 and T > 0, in each arithmetic mode, and with the observables
that add work at T > 0 (band_energy_excess runs a second, T = 0 sweep; free_energy reads
the log Z of the forward scan that draws the band); then the hierarchical lattice at T = 0
and T > 0. Compilation is excluded (every
configuration runs once before it is timed); best of ``--repeat``; every configuration of
a size is timed in the same run, so the ratios are side by side. A benchmark, not a test:
it prints a table and writes JSON.

    python experiments/temperature/cost.py [--sizes 128,256] [--batch 8] [--json F]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import jax
import jax.numpy as jnp

import jaxshear
from jaxshear.ensemble.simulation import _kernels

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from density_correlation_cost import best

BASE = ("mean_density", "hamming_distance", "band_density")
CONFIGS = {  # name: (temperature, arithmetic, observables)
    "T=0 exact": (0.0, "exact", BASE),
    "T=0 float32": (0.0, "float32", BASE),
    "T=0.1 float32": (0.1, "float32", BASE),
    "T=0.1 float64": (0.1, "float64", BASE),
    "T=0.1 exact": (0.1, "exact", BASE),
    "T=0.1 float32 + band_energy_excess": (0.1, "float32", (*BASE, "band_energy_excess")),
    "T=0.1 float32 + free_energy": (0.1, "float32", (*BASE, "free_energy")),
    "T=10 float32": (10.0, "float32", BASE),
}
# the hierarchical lattice (b = s = 2, N x N bonds): at T = 0 a step updates the band's
# blocks only (O(b N)); at T > 0 it computes every block's free energy (O(N**2))
HIERARCHICAL = {
    "T=0 exact": (0.0, "exact", BASE),
    "T=0 float32": (0.0, "float32", BASE),
    "T=0.1 float32": (0.1, "float32", BASE),
    "T=0.1 float64": (0.1, "float64", BASE),
}
HIERARCHICAL_SIZES = (64, 256)


def step_cost(n, batch, chunk, repeat, temperature, mode, obs, lattice=("square", "site")):
    model = jaxshear.model(*lattice, n, observables=obs, temperature=temperature, arithmetic=mode)
    with jax.enable_x64(True):
        k = _kernels(model, chunk, tuple(jax.devices()[:1]))
        ids, seed = jnp.arange(batch), jnp.int64(0)
        state = [k["initial"](seed, ids)]
        t0 = [0]

        def chunk_once():
            state[0], rec = k["chunk"](state[0], seed, ids, jnp.int64(t0[0]), jnp.int64(chunk))
            jax.block_until_ready(rec)
            t0[0] += chunk

        chunk_once()
        return best(chunk_once, repeat) / chunk


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="128,256")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    report = {
        "machine": platform.processor() or platform.machine(),
        "jax": jax.__version__,
        "batch": args.batch,
        "chunk": args.chunk,
        "repeat": args.repeat,
    }
    for n in map(int, args.sizes.split(",")):
        sites = n * n * args.batch
        costs = {}
        for name, (t, mode, obs) in CONFIGS.items():
            costs[name] = step_cost(n, args.batch, args.chunk, args.repeat, t, mode, obs)
        base = costs["T=0 exact"]
        for name, s in costs.items():
            print(
                f"N = {n:4d} {name:36s} {s * 1e6:9.1f} us per step of {args.batch} samples, "
                f"{s / sites * 1e9:6.2f} ns per site-step ({s / base:5.2f}x T=0 exact)",
                flush=True,
            )
        report[str(n)] = {
            name: {"step_s": s, "ns_per_site_step": s / sites * 1e9} for name, s in costs.items()
        }
    report["hierarchical"] = {}
    for n in HIERARCHICAL_SIZES:
        lat = ("hierarchical", "bond")
        costs = {
            name: step_cost(n, args.batch, args.chunk, args.repeat, t, mode, obs, lat)
            for name, (t, mode, obs) in HIERARCHICAL.items()
        }
        base = costs["T=0 exact"]
        for name, s in costs.items():
            print(
                f"hierarchical N = {n:4d} {name:22s} {s * 1e6:9.1f} us per step of "
                f"{args.batch} samples ({s / base:6.2f}x T=0 exact)",
                flush=True,
            )
        report["hierarchical"][str(n)] = {name: {"step_s": s} for name, s in costs.items()}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
            f.write("\n")


if __name__ == "__main__":
    main()
