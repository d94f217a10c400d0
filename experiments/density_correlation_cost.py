"""What density_correlation costs: the CPU time of a compiled chunk of steps (per step)
and of one measurement at a grid point, with and without it (and with persistence, the
other O(L)-per-step two-time observable, for comparison), then the CPU time of a whole
simulate() with and without it. Compilation is excluded (every configuration runs once
before it is timed); best of ``--repeat``. A benchmark, not a test: it prints a table and
writes JSON.

    python experiments/density_correlation_cost.py [--sizes 128,256] [--batch 4]
        [--json docs/density-correlation-cost.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import jax
import jax.numpy as jnp

import jaxshear
from jaxshear.ensemble.simulation import _kernels

BASE = ("mean_density", "hamming_distance", "band_density")
RUNS = {
    "base": (BASE, False),
    "base + density_correlation": ((*BASE, "density_correlation"), True),
    "base + persistence": ((*BASE, "persistence"), True),
}
WAITING = (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100)  # t_w / N


def best(f, repeat):
    times = []
    for _ in range(repeat):
        c0 = time.process_time()
        f()
        times.append(time.process_time() - c0)
    return min(times)


def kernel_costs(n, batch, chunk, repeat):
    """Per-step CPU time of a chunk and the CPU time of one measurement, per run."""
    tw = tuple(round(f * n) for f in WAITING)
    out = {}
    for name, (obs, aging) in RUNS.items():
        model = jaxshear.model(
            "square", "site", n, observables=obs, waiting_times=tw if aging else ()
        )
        with jax.enable_x64(True):
            k = _kernels(model, chunk, tuple(jax.devices()[:1]))
            ids, seed = jnp.arange(batch), jnp.int64(0)
            state = [k["initial"](seed, ids)]

            def chunk_once(k=k, ids=ids, seed=seed, state=state):
                state[0], rec = k["chunk"](state[0], seed, ids, jnp.int64(0), jnp.int64(chunk))
                jax.block_until_ready(rec)

            def measure_once(k=k, ids=ids, seed=seed, state=state):
                jax.block_until_ready(k["measure"](state[0], seed, ids, jnp.int64(0)))

            chunk_once()
            measure_once()
            out[name] = {
                "step_us": best(chunk_once, repeat) / chunk * 1e6,
                "measure_ms": best(measure_once, repeat) * 1e3,
            }
    return out


def scene_costs(n, samples, t_over_n, repeat):
    """CPU time of simulate() to t = t_over_n N (default grid), per run."""
    steps = int(t_over_n * n)
    tw = tuple(round(f * n) for f in WAITING if f * n <= steps / 10)
    out = {}
    for name, (obs, aging) in RUNS.items():
        kw = {"observables": obs, "waiting_times": tw if aging else ()}

        def once(seed, kw=kw):
            model = jaxshear.model("square", "site", n, **kw)
            jaxshear.simulate(model, samples=samples, steps=steps, seed=seed)

        once(0)  # compile
        out[name] = {
            "cpu_s": best(lambda: once(1), repeat),
            "waiting_times": len(tw) if aging else 0,
        }
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="128,256")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--t-over-n", type=float, default=100.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    report = {"machine": platform.processor() or platform.machine(), "jax": jax.__version__}
    for n in map(int, args.sizes.split(",")):
        kern = kernel_costs(n, args.batch, args.chunk, args.repeat)
        base = kern["base"]["step_us"]
        for name, v in kern.items():
            print(
                f"N = {n:4d} {name:28s} {v['step_us']:8.2f} us per step of {args.batch} samples "
                f"({v['step_us'] / base:.3f}x), one measurement {v['measure_ms']:7.3f} ms",
                flush=True,
            )
        scenes = scene_costs(n, args.batch, args.t_over_n, max(1, args.repeat // 2))
        base = scenes["base"]["cpu_s"]
        for name, v in scenes.items():
            print(
                f"N = {n:4d} {name:28s} simulate to t = {args.t_over_n:g} N: {v['cpu_s']:7.3f} s "
                f"CPU ({v['cpu_s'] / base:.3f}x, {v['waiting_times']} waiting times)",
                flush=True,
            )
        report[str(n)] = {"kernels": kern, "simulate": scenes}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
