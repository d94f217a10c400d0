"""Throughput of jaxshear against NumPy and numba, timed side by side in one run.

Prints tables and writes JSON. jaxshear runs with its default batch, autotuned on this
machine ("batch"; measured once per configuration and cached, see ``jaxshear cache``),
and where the L2 rule's default differs ("L2 b") with that too, side by side ("x L2":
the autotuned rate over the L2 rule's). Throughput is in cell-updates per second: cells of the
lattice x samples x steps / seconds per step. For jaxshear the time per step is measured
differentially, (wall(2T) - wall(T)) / T over whole ``jaxshear.simulate`` calls, so that
the fixed setup (random initial field, final measurement, result assembly) is reported
apart ("setup s"), like the compile time; the baselines are timed on their step loops
alone (runs of at least ``--numpy-work`` and ``--numba-work`` cell-updates, the NumPy
ones of at least 0.5 s, the numba ones of at least the jaxshear steps). Every wall time
is the median of ``--repeats`` runs; the baselines run right after the jaxshear runs of
the same configuration. This is a benchmark, not a test.

    python experiments/benchmark.py                     # the full CPU table (long)
    python experiments/benchmark.py --quick             # a short subset
    python experiments/benchmark.py --preset gpu        # experiments/benchmark_gpu.py

Baselines (exact mode, every lattice and disorder, integer levels; experiments/baselines.py):
a plain NumPy implementation (loop over columns, vectorized over rows and samples) and a
numba loop (per sample, loop over columns and rows, ghost cells, branch-free, int8
choices), serial and with ``prange`` over samples; all are checked against
``jaxshear.find_band`` first. For bond disorder the cells are the bonds.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import jaxshear

jaxshear.use_cpu_cores()  # one JAX device per core, before JAX starts

import jax  # noqa: E402
import numpy as np  # noqa: E402
from baselines import (  # noqa: E402
    check_baseline,
    field_shape,
    make_numba_kernels,
    numpy_step,
)

from jaxshear.core.arithmetic import Arithmetic  # noqa: E402
from jaxshear.core.lattice import Lattice, lattice_of  # noqa: E402
from jaxshear.dynamics import Model  # noqa: E402
from jaxshear.ensemble import autotune  # noqa: E402
from jaxshear.ensemble import simulation as ensemble  # noqa: E402
from jaxshear.ensemble.hostloop import time_batch  # noqa: E402
from jaxshear.ensemble.memory import auto_batch, batch_cache_bytes  # noqa: E402

BITS = 20


def check_baselines(variants, numba_kernels) -> None:
    """Every baseline to be timed against ``jaxshear.find_band`` (experiments/baselines.py)."""
    for lattice, disorder in variants:
        kernels = None if numba_kernels is None else numba_kernels[lattice, disorder]
        check_baseline(lattice, disorder, kernels, bits=BITS)


def median_time(fn, repeats):
    times = []
    for r in range(repeats):
        t0 = time.perf_counter()
        fn(r)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def time_jaxshear(
    lattice, n, samples, steps, mode, repeats, observables=None, disorder="site", batch_size=None
):
    shape = {"arithmetic": mode, "bits": BITS if mode == "exact" else None}
    if observables is not None:
        shape["observables"] = observables
    kw = {
        "model": jaxshear.model(lattice, disorder, n, **shape),
        "samples": samples,
        "steps": steps,
        "execution": jaxshear.Execution(batch_size=batch_size, chunk=min(steps, 256)),
    }
    t0 = time.perf_counter()
    jaxshear.simulate(seed=0, **kw)
    first = time.perf_counter() - t0
    wall = median_time(lambda r: jaxshear.simulate(seed=r + 1, **kw), repeats)
    kw2 = {**kw, "steps": 2 * steps}
    jaxshear.simulate(seed=0, **kw2)  # same kernels; warms the host path
    wall2 = median_time(lambda r: jaxshear.simulate(seed=r + 1, **kw2), repeats)
    per_step = (wall2 - wall) / steps
    if wall2 - wall < 0.2 * wall2:  # noise comparable to the work: use the whole call
        per_step = wall2 / (2 * steps)
    setup = max(wall - per_step * steps, 0.0)
    return per_step * steps, max(first - wall, 0.0), setup


def batches(lattice, n, samples, mode, chunk, disorder="site"):
    """(the L2 rule's default batch, the autotuned default batch and where it came from):
    the defaults a run of this configuration gets with autotuning off and on (the tuned
    one measured now, or read from this machine's cache: ``jaxshear cache``)."""
    model = Model(
        Lattice(lattice, disorder, n, n), Arithmetic(mode, BITS if mode == "exact" else None)
    )
    devices = tuple(jax.devices())
    rule = auto_batch(model, samples, len(devices), chunk, None, batch_cache_bytes(devices))
    tuned, source = autotune.default_batch(model, samples, devices, chunk, timer=time_batch)
    return rule, tuned, source


def memory_per_sample(lattice, n, samples, mode, chunk, disorder="site"):
    """XLA's own account of one compiled chunk (arguments + temporaries), per sample."""
    model = Model(
        Lattice(lattice, disorder, n, n), Arithmetic(mode, BITS if mode == "exact" else None)
    )
    devices = tuple(jax.devices())
    batch = -(-samples // len(devices)) * len(devices)
    kernels = ensemble._kernels(model, chunk, devices)
    with jax.enable_x64(True):
        ids = jax.numpy.arange(batch)
        state = kernels["initial"](jax.numpy.int64(0), ids)
        stats = (
            kernels["chunk"]
            .lower(state, jax.numpy.int64(0), ids, jax.numpy.int64(0), jax.numpy.int64(chunk))
            .compile()
            .memory_analysis()
        )
    per_device = stats.argument_size_in_bytes + stats.temp_size_in_bytes
    return per_device * len(devices) / batch


def time_numpy(lattice, disorder, n, samples, steps, repeats, min_seconds=0.5):
    """(median wall time, steps) of NumPy runs of at least ``steps`` steps and, judged by
    a first step, ``min_seconds``."""
    rng = np.random.default_rng(1)
    shape = field_shape(lattice, disorder, n)
    field = rng.integers(0, 2**BITS, size=(*shape, samples)).astype(np.int32)
    band_cells = n - 1 if disorder == "bond" else n
    t0 = time.perf_counter()
    numpy_step(field, rng.integers(0, 2**BITS, size=(band_cells, samples)), lattice, disorder)
    steps = max(steps, int(np.ceil(min_seconds / (time.perf_counter() - t0))))
    new = rng.integers(0, 2**BITS, size=(steps, band_cells, samples)).astype(np.int32)

    def run(_):
        for t in range(steps):
            numpy_step(field, new[t], lattice, disorder)

    return median_time(run, repeats), steps


def time_numba(fn, lattice, disorder, n, samples, steps, repeats):
    shape = (samples, *field_shape(lattice, disorder, n))
    fields = np.random.default_rng(2).integers(0, 2**BITS, size=shape).astype(np.int32)
    fn(fields.copy(), 1, BITS, 0)  # compile / warm up
    return median_time(lambda r: fn(fields, steps, BITS, r), repeats)


# (lattice, disorder, mode, N, samples): the configurations of the speed goals
TARGETS = [
    *[(lat, dis, "exact", 256, 64) for lat in ("square", "tilted") for dis in ("site", "bond")],
    ("square", "site", "float32", 256, 64),
    ("square", "site", "exact", 64, 64),
    ("square", "site", "exact", 512, 16),
    *[("square", "site", "exact", n, s) for n in (1024, 2048) for s in (1, 2, 4)],
]


def main(argv=None) -> None:
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--preset", choices=["cpu", "targets", "gpu"], default="cpu")
    known, rest = pre.parse_known_args(argv)
    if known.preset == "gpu":  # its own options: benchmark_gpu.py --help
        import benchmark_gpu

        raise SystemExit(benchmark_gpu.main(rest))
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--preset",
        choices=["cpu", "targets", "gpu"],
        default="cpu",
        help="cpu: the full table; targets: the configurations the speed goals name "
        "(docs/speed.md: N = 256 with 64 samples on every lattice and disorder, float32 "
        "against exact, N = 1024 and 2048 with 1-4 samples, N = 64 and 512)",
    )
    p.add_argument("--quick", action="store_true", help="N = 64, 256; samples 1, 64")
    p.add_argument("--sizes", type=int, nargs="+")
    p.add_argument("--samples", type=int, nargs="+")
    p.add_argument("--lattices", nargs="+", default=["square", "tilted"])
    p.add_argument("--disorders", nargs="+", default=["site", "bond"])
    p.add_argument("--modes", nargs="+", default=["exact", "float32"])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument(
        "--work",
        type=float,
        default=1e9,
        help="cell-updates per timed jaxshear run (sets the number of steps)",
    )
    p.add_argument("--numpy-work", type=float, default=1e8, help="cell-updates per timed NumPy run")
    p.add_argument(
        "--numba-work",
        type=float,
        default=5e9,
        help="cell-updates per timed numba run, at least (at least the jaxshear steps)",
    )
    p.add_argument("--no-baselines", action="store_true")
    p.add_argument("--json", default="benchmark.json")
    args = p.parse_args(argv)
    if args.quick:
        sizes, samples = [64, 256], [1, 64]
    else:
        sizes, samples = [64, 128, 256, 512], [1, 16, 64, 256]
    sizes, samples = args.sizes or sizes, args.samples or samples

    numba_kernels = None
    if not args.no_baselines:
        try:
            numba_kernels = make_numba_kernels()
        except ImportError:
            print("numba is not installed (pip install -e '.[bench]'): no numba baseline")
    if args.preset == "targets":
        args.lattices, args.disorders = ["square", "tilted"], ["site", "bond"]
    if not args.no_baselines and "exact" in args.modes:
        variants = [(lat, dis) for lat in args.lattices for dis in args.disorders]
        check_baselines(variants, numba_kernels)

    dev = jax.devices()
    meta = {
        "jaxshear": jaxshear.__version__,
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "devices": len(dev),
        "device_kind": dev[0].device_kind,
        "machine": platform.machine(),
        "processor": platform.processor(),
        "python": platform.python_version(),
        "cores": jaxshear.core.devices.cores(),
        "bits": BITS,
    }
    print(
        f"jaxshear {meta['jaxshear']}, JAX {meta['jax']}, {meta['backend']} "
        f"({meta['device_kind']}) x {meta['devices']} devices, {meta['cores']} cores"
    )
    print(
        "cell-updates/s (cells: sites, or bonds for bond disorder); ratios are jaxshear / "
        "baseline, same configuration, same run"
    )
    head = (
        f"{'lattice':7} {'dis':4} {'mode':7} {'N':>4} {'S':>5} {'steps':>6} {'jaxshear':>9} "
        f"{'compile':>7} {'setup':>6} {'MB/smp':>7} {'numpy':>9} {'x np':>6} {'numba1':>9} "
        f"{'x nb1':>6} "
        f"{'numbaP':>9} {'x nbP':>6} {'batch':>5} {'L2 b':>5} {'L2 rule':>9} {'x L2':>5}"
    )
    print(head)
    rows = []
    configs = [
        (lat, dis, mode, n, s)
        for lat in args.lattices
        for dis in args.disorders
        for mode in args.modes
        for n in sizes
        for s in samples
    ]
    if args.preset == "targets":
        configs = TARGETS
    for lattice, disorder, mode, n, s in configs:
        cells = lattice_of(lattice, disorder, size=n).n_cells
        steps = int(min(max(64, args.work / (cells * s)), 200_000))
        chunk = min(steps, 256)
        rule, tuned, source = batches(lattice, n, s, mode, chunk, disorder)
        wall, compile_s, setup = time_jaxshear(
            lattice, n, s, steps, mode, args.repeats, disorder=disorder, batch_size=tuned
        )
        rate = cells * s * steps / wall
        rule_rate = rate  # the same batch: the same run
        if rule != tuned:  # the L2 rule's default, timed side by side
            rule_wall = time_jaxshear(
                lattice, n, s, steps, mode, args.repeats, disorder=disorder, batch_size=rule
            )[0]
            rule_rate = cells * s * steps / rule_wall
        mem = memory_per_sample(lattice, n, s, mode, min(steps, 256), disorder)
        row = {
            "lattice": lattice,
            "disorder": disorder,
            "mode": mode,
            "N": n,
            "samples": s,
            "steps": steps,
            "cell_updates_per_s": rate,
            "compile_s": compile_s,
            "setup_s": setup,
            "bytes_per_sample": mem,
            "batch": tuned,
            "batch_source": source,
            "l2_rule_batch": rule,
            "l2_rule_cell_updates_per_s": rule_rate,
        }
        if mode == "exact" and not args.no_baselines:
            np_steps = max(1, int(args.numpy_work / (cells * s)))
            np_wall, np_steps = time_numpy(lattice, disorder, n, s, np_steps, args.repeats)
            row["numpy"] = cells * s * np_steps / np_wall
            if numba_kernels is not None:
                kernels = numba_kernels[lattice, disorder]
                nb_steps = max(steps, int(args.numba_work / (cells * s)))
                for key, fn in (
                    ("numba_serial", kernels.run_serial),
                    ("numba_prange", kernels.run_parallel),
                ):
                    nb_wall = time_numba(fn, lattice, disorder, n, s, nb_steps, args.repeats)
                    row[key] = cells * s * nb_steps / nb_wall
        rows.append(row)

        def fmt(key, row=row, rate=rate):
            if key not in row:
                return f"{'':>9} {'':>6}"
            return f"{row[key]:9.3g} {rate / row[key]:6.2f}"

        print(
            f"{lattice:7} {disorder:4} {mode:7} {n:4d} {s:5d} {steps:6d} {rate:9.3g} "
            f"{compile_s:7.2f} {setup:6.2f} {mem / 2**20:7.2f} {fmt('numpy')} "
            f"{fmt('numba_serial')} {fmt('numba_prange')} {tuned:5d} {rule:5d} "
            f"{rule_rate:9.3g} {rate / rule_rate:5.2f}",
            flush=True,
        )

    if args.preset == "cpu" and not args.quick:
        print("\nOnly what a scene asks for: one observable against all three, same run")
        for n, s in [(64, 16), (256, 16)]:
            steps = max(8, int(args.work / (n * n * s)))
            full = time_jaxshear("square", n, s, steps, "exact", args.repeats)[0]
            one = time_jaxshear(
                "square", n, s, steps, "exact", args.repeats, observables=("mean_density",)
            )[0]
            rows.append(
                {
                    "comparison": "scene observables",
                    "N": n,
                    "samples": s,
                    "all_three_s": full,
                    "mean_density_only_s": one,
                }
            )
            print(
                f"N={n} S={s}: all three {n * n * s * steps / full:.3g}/s, mean_density "
                f"only {n * n * s * steps / one:.3g}/s (ratio {full / one:.2f})"
            )
    Path(args.json).write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
