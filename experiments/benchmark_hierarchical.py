"""Cost per step on the hierarchical lattice against the number of generations n.

Times, side by side in one run for each n, one step of the jaxshear dynamics (the
incremental update: only the band's blocks are recomputed, O(b N) work), the same
incremental update written as numba loops (experiments/baselines_hierarchical.py: one
sample after another, and over the cores with ``prange``; checked against jaxshear
before anything is timed) and one step of the naive alternative (the full recursion over
every block, O((b s)**n) work, then the backtrack, jitted and vmapped over the batch;
its band is checked against jaxshear.find_band),
exact arithmetic, microseconds per step and sample (wall time / samples). The dynamics
step is measured differentially over whole ``jaxshear.simulate`` calls,
(wall(2T) - wall(T)) / T, so setup and compilation are excluded; the numba loops over
calls of T steps. Prints a table and writes JSON. This is a benchmark, not a test.

    python experiments/benchmark_hierarchical.py            # n = 2..12, b = s = 2
    python experiments/benchmark_hierarchical.py --branches 3 --max-n 8
    python experiments/benchmark_hierarchical.py --batch-size 2 --no-full
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import jaxshear

jaxshear.use_cpu_cores()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxshear.core.ties import first_minimum  # noqa: E402

try:
    import baselines_hierarchical as baseline
    import numba  # noqa: F401
except ImportError:  # numba is a benchmark extra: pip install -e ".[bench]"
    baseline = None


def median_time(fn, repeats):
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        fn(r)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def dynamics_step(n, b, s, samples, steps, repeats, batch_size=None):
    model = jaxshear.model(
        "hierarchical", "bond", s**n, branches=b, segments=s, observables=["mean_density"]
    )
    execution = jaxshear.Execution(batch_size=batch_size, chunk=min(steps, 1024))
    kw = {"model": model, "samples": samples, "execution": execution}
    jaxshear.simulate(seed=0, steps=steps, **kw)
    jaxshear.simulate(seed=0, steps=2 * steps, **kw)
    w1 = median_time(lambda r: jaxshear.simulate(seed=r + 1, steps=steps, **kw), repeats)
    w2 = median_time(lambda r: jaxshear.simulate(seed=r + 1, steps=2 * steps, **kw), repeats)
    if w2 - w1 < 0.2 * w2:  # noise comparable to the work: use the whole call
        return w2 / (2 * steps)
    return (w2 - w1) / steps


def plain_band(bonds, n, s, b):
    """The band by the full recursion over every block, levels as (s**k, b**k) arrays
    (no layout for an incremental update), then its rows: the naive alternative."""
    level, choices = bonds, [None] * n
    for k in range(n - 1, -1, -1):
        xs, yb = level.shape
        sums = level.reshape(xs // s, s, yb // b, b).sum(axis=1, dtype=bonds.dtype)
        level, choices[k] = first_minimum(sums[..., beta] for beta in range(b))
    rows = jnp.zeros(1, jnp.int32)
    for k in range(n):
        rows = jnp.repeat(rows * b + choices[k][jnp.arange(s**k), rows].astype(jnp.int32), s)
    return level[0, 0], rows


def check_plain_band(b, s):
    rng = np.random.default_rng(1)
    for n in (1, 2, 4):
        for levels in (3, 2**20):
            field = rng.integers(0, levels, (s**n, b**n)).astype(np.int32)
            energy, rows = jax.jit(lambda f, n=n: plain_band(f, n, s, b))(field)
            ref = jaxshear.find_band(field, "hierarchical", "bond", branches=b, segments=s)
            assert np.array_equal(np.asarray(rows), ref.rows), "full recursion: band differs"
            assert int(energy) == ref.energy, "full recursion: energy differs"


def full_step(n, b, s, samples, repeats):
    step = jax.jit(jax.vmap(lambda f: plain_band(f, n, s, b)))

    rng = np.random.default_rng(0)
    bonds = jnp.asarray(rng.integers(0, 2**20, (samples, s**n, b**n), dtype=np.int32))
    jax.block_until_ready(step(bonds))
    reps = max(1, int(2e8 / bonds.size))  # about 2e8 bond visits per timing
    return (
        median_time(lambda r: [jax.block_until_ready(step(bonds)) for _ in range(reps)], repeats)
        / reps
    )


def numba_step(kernels, name, n, b, s, samples, steps, repeats):
    """Seconds per step of the numba loop ``name`` over a batch of ``samples``."""
    rng = np.random.default_rng(0)
    bonds = rng.integers(0, 2**baseline.BITS, (samples, s**n, b**n)).astype(np.int32)
    costs, choices = baseline.batch_of(kernels, bonds, n, s, b)
    run = kernels[name]
    run(costs, choices, 8, baseline.BITS, 0, n, s, b)  # compiled (or loaded) and warm
    return (
        median_time(lambda r: run(costs, choices, steps, baseline.BITS, r + 1, n, s, b), repeats)
        / steps
    )


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--branches", type=int, default=2)
    p.add_argument("--segments", type=int, default=2)
    p.add_argument("--min-n", type=int, default=2)
    p.add_argument("--max-n", type=int, default=12)
    p.add_argument("--samples", type=int, default=16)
    p.add_argument("--batch-size", type=int, default=None, help="default: jaxshear's choice")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--no-full", action="store_true", help="skip the full recursion")
    p.add_argument("--no-numba", action="store_true", help="skip the numba baseline")
    p.add_argument("--json", default="benchmark-hierarchical.json")
    args = p.parse_args(argv)
    b, s = args.branches, args.segments
    check_plain_band(b, s)
    kernels = None
    if baseline is not None and not args.no_numba:
        kernels = baseline.make_numba_kernels()
        baseline.check(kernels)  # same bands and dynamics as jaxshear, before timing
    flags = os.environ.get("XLA_FLAGS", "")
    batch = (
        "jaxshear's default batch" if args.batch_size is None else f"batches of {args.batch_size}"
    )
    print(
        f"hierarchical b = {b}, s = {s}, {args.samples} samples in {batch}, "
        f"{jax.device_count()} JAX devices ({platform.processor() or platform.machine()}); "
        f"numba: {'serial and prange' if kernels else 'not run'}; XLA_FLAGS={flags!r}"
    )
    print(
        f"{'n':>3} {'N':>6} {'bonds':>9} {'jaxshear':>9} {'numba':>8} {'prange':>8} "
        f"{'jax/numba':>9} {'full':>9}   (us per step and sample)"
    )
    rows = []
    for n in range(args.min_n, args.max_n + 1):
        bonds = (b * s) ** n
        # enough steps that the timed work (seconds) dwarfs the setup of a simulate call
        steps = int(min(max(2e8 / (args.samples * b * s**n), 512), 20000))
        inc = dynamics_step(n, b, s, args.samples, steps, args.repeats, args.batch_size)
        inc /= args.samples
        row = {"n": n, "N": s**n, "bonds": bonds, "steps_timed": steps}
        row["step_s_per_sample"] = inc
        serial = prange = full = None
        if kernels is not None:
            serial = numba_step(kernels, "run_serial", n, b, s, args.samples, steps, args.repeats)
            prange = numba_step(kernels, "run_parallel", n, b, s, args.samples, steps, args.repeats)
            serial, prange = serial / args.samples, prange / args.samples
            row["numba_serial_s_per_sample"] = serial
            row["numba_prange_s_per_sample"] = prange
        if not args.no_full:
            full = full_step(n, b, s, args.samples, args.repeats) / args.samples
            row["full_recursion_s_per_sample"] = full
        rows.append(row)

        def us(v):
            return f"{v * 1e6:.2f}" if v is not None else "-"

        ratio = f"{inc / serial:.2f}" if serial else "-"
        print(
            f"{n:>3} {s**n:>6} {bonds:>9} {us(inc):>9} {us(serial):>8} {us(prange):>8} "
            f"{ratio:>9} {us(full):>9}",
            flush=True,
        )
    Path(args.json).write_text(
        json.dumps(
            {
                "branches": b,
                "segments": s,
                "samples": args.samples,
                "batch_size": args.batch_size,
                "devices": jax.device_count(),
                "jax": jax.__version__,
                "xla_flags": flags,
                "rows": rows,
            },
            indent=1,
        )
    )
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
