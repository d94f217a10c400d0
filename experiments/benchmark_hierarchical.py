"""Cost per step on the hierarchical lattice against the number of generations n.

Times, side by side in one run for each n, one step of the jaxshear dynamics (the
incremental update: only the band's blocks are recomputed, O(b N) work) and one step of
the naive alternative (the full recursion over every block, O((b s)**n) work, then the
backtrack), both jitted and vmapped over the same batch of samples, exact arithmetic.
The dynamics step is measured differentially over whole ``jaxshear.simulate`` calls,
(wall(2T) - wall(T)) / T, so setup and compilation are excluded. Prints a table and
writes JSON. This is a benchmark, not a test.

    python experiments/benchmark_hierarchical.py            # n = 2..12, b = s = 2
    python experiments/benchmark_hierarchical.py --branches 3 --max-n 8
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import jaxshear

jaxshear.use_cpu_cores()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxshear import hierarchical  # noqa: E402


def median_time(fn, repeats):
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        fn(r)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def dynamics_step(n, b, s, samples, steps, repeats):
    kw = {
        "lattice": "hierarchical",
        "disorder": "bond",
        "size": s**n,
        "branches": b,
        "segments": s,
        "samples": samples,
        "observables": ["mean_density"],
        "chunk": min(steps, 1024),
    }
    jaxshear.simulate(seed=0, steps=steps, **kw)
    jaxshear.simulate(seed=0, steps=2 * steps, **kw)
    w1 = median_time(lambda r: jaxshear.simulate(seed=r + 1, steps=steps, **kw), repeats)
    w2 = median_time(lambda r: jaxshear.simulate(seed=r + 1, steps=2 * steps, **kw), repeats)
    if w2 - w1 < 0.2 * w2:  # noise comparable to the work: use the whole call
        return w2 / (2 * steps)
    return (w2 - w1) / steps


def full_step(n, b, s, samples, repeats):
    @jax.jit
    def step(bonds):
        def one(f):
            pyr = hierarchical.full_recursion(f, n, s, b)
            return hierarchical.energy(pyr), hierarchical.band_rows(pyr, n, s, b)[-1]

        return jax.vmap(one)(bonds)

    rng = np.random.default_rng(0)
    bonds = jnp.asarray(rng.integers(0, 2**20, (samples, s**n, b**n), dtype=np.int32))
    jax.block_until_ready(step(bonds))
    reps = max(1, int(2e8 / bonds.size))  # about 2e8 bond visits per timing
    return (
        median_time(lambda r: [jax.block_until_ready(step(bonds)) for _ in range(reps)], repeats)
        / reps
    )


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--branches", type=int, default=2)
    p.add_argument("--segments", type=int, default=2)
    p.add_argument("--min-n", type=int, default=2)
    p.add_argument("--max-n", type=int, default=12)
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", default="benchmark-hierarchical.json")
    args = p.parse_args(argv)
    b, s = args.branches, args.segments
    print(
        f"hierarchical b = {b}, s = {s}, {args.samples} samples per batch, "
        f"{jax.device_count()} JAX devices ({platform.processor() or platform.machine()})"
    )
    print(
        f"{'n':>3} {'N':>6} {'bonds':>9} {'step us/sample':>14} {'full us/sample':>14} {'ratio':>7}"
    )
    rows = []
    for n in range(args.min_n, args.max_n + 1):
        bonds = (b * s) ** n
        steps = int(min(max(2e7 / (args.samples * b * s**n * n), 256), 20000))
        inc = dynamics_step(n, b, s, args.samples, steps, args.repeats) / args.samples
        full = full_step(n, b, s, args.samples, args.repeats) / args.samples
        rows.append(
            {
                "n": n,
                "N": s**n,
                "bonds": bonds,
                "steps_timed": steps,
                "step_s_per_sample": inc,
                "full_recursion_s_per_sample": full,
            }
        )
        print(
            f"{n:>3} {s**n:>6} {bonds:>10} {inc * 1e6:>15.2f} {full * 1e6:>15.2f} "
            f"{full / inc:>7.1f}",
            flush=True,
        )
    Path(args.json).write_text(
        json.dumps(
            {
                "branches": b,
                "segments": s,
                "samples": args.samples,
                "devices": jax.device_count(),
                "jax": jax.__version__,
                "rows": rows,
            },
            indent=1,
        )
    )
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
