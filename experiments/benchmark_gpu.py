"""GPU preset of the benchmark: throughput of jaxshear's compiled chunk with and without
XLA GPU command buffers for while loops, as a benchmark axis.

    PYTHONPATH=. python experiments/benchmark_gpu.py            # or benchmark.py --preset gpu
    PYTHONPATH=. python experiments/benchmark_gpu.py --tiny     # seconds, on CPU too

Square lattice, site disorder, exact arithmetic (20 bits), all three observables; N =
256, 512, 1024 at 1024, 4096 and 16384 samples in one batch on the device, each under
three XLA settings (the axis "setting"):

- ``default``: XLA's own command buffers (fusions, library calls, conditionals, ...; no
  while loops), every loop iteration launched from the host;
- ``while``: ``--xla_gpu_enable_command_buffer=+WHILE`` (the default set plus WHILE: a
  while loop whose body and condition are all commands is recorded into the command
  buffer, CUDA graph conditional nodes, instead of being driven from the host);
- ``while_unroll``: the same and ``--xla_gpu_command_buffer_unroll_loops=true`` (a loop
  with a known trip count, the column scans of the sweep and the backtrack, is unrolled
  into the command buffer).

XLA reads XLA_FLAGS when JAX starts its backend, so each setting runs in a child process
of its own; this process starts no JAX backend (run as a script it imports neither jax
nor jaxshear; benchmark.py imports both but computes nothing before it dispatches). A
child's XLA_FLAGS are the caller's, then the setting's flags; ``import jaxshear`` then adds
its XLA:CPU option (jaxshear.core.devices), and the child records the flags it ran with.

Per configuration: the compile time of the chunk kernel (``lower().compile()``), the
cell-updates per second of its steps (cells x samples x steps / s; the chunk kernel
called directly, as the host loop of ``jaxshear.simulate`` calls it, synchronised on its
outputs, without the host loop's copy and bookkeeping of the records; time per step
measured differentially, (wall(2k) - wall(k)) / k steps, medians, so that the fixed cost
of a call is reported apart as "call s", and the first call, which also builds the
command buffers, as first_call_s), the device memory per sample (XLA's
``memory_analysis`` of the compiled chunk: arguments + outputs + temporaries - aliases,
divided by the batch) beside jaxshear.ensemble.memory's estimate, how many command buffers and
while loops the compiled chunk has (``command_buffer`` computations in its optimised
HLO, and the while loops directly inside them), and a checksum of two steps (the records
and the field: equal across settings, or the table says so). The initial state of a
large batch is built in pieces into one donated buffer (the initial-state kernel needs
about 24 bytes per cell and sample, several times the running chunk). A sample count
whose estimated or compiled memory exceeds the device's
(``memory_stats()["bytes_limit"]``; ``--memory-limit``) is skipped and recorded with the
reason, and so is a configuration that would overrun the time budget (``--budget-s``,
shared by the settings). Prints a table and writes JSON (``--json``). This is a
benchmark, not a test; it imports no xarray, netCDF4 or plotting.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BITS = 20
SETTINGS = {
    "default": "",
    "while": "--xla_gpu_enable_command_buffer=+WHILE",
    "while_unroll": (
        "--xla_gpu_enable_command_buffer=+WHILE --xla_gpu_command_buffer_unroll_loops=true"
    ),
}
MEM_FRACTION = "0.90"  # XLA_PYTHON_CLIENT_MEM_FRACTION for the children, unless set
INIT_FRACTION = 0.125  # of the memory limit, for one piece of the initial state
# file I/O and plotting, which the preset must not import (the GPU machines lack netCDF4)
IO_MODULES = (
    "xarray",
    "netCDF4",
    "h5netcdf",
    "matplotlib",
    "jaxshear.files.io",
    "jaxshear.files.plots",
)
TINY = {"sizes": [16], "samples": [2, 4], "target_s": 0.002, "repeats": 1, "chunk": 8}


def parse(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[256, 512, 1024], help="N (L = W)")
    p.add_argument("--samples", type=int, nargs="+", default=[1024, 4096, 16384])
    p.add_argument("--settings", nargs="+", choices=list(SETTINGS), default=list(SETTINGS))
    p.add_argument("--mode", choices=["exact", "float32"], default="exact")
    p.add_argument("--chunk", type=int, default=256, help="steps per compiled chunk")
    p.add_argument(
        "--target-s", type=float, default=0.2, help="seconds of steps per timed call group"
    )
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument(
        "--budget-s",
        type=float,
        default=270.0,
        help="wall seconds for all settings together (each gets its share)",
    )
    p.add_argument(
        "--memory-limit",
        type=float,
        help="device bytes to plan with (default: the device's bytes_limit; on CPU the "
        "host's available memory)",
    )
    p.add_argument(
        "--tiny",
        action="store_true",
        help="N = 16; 2 and 4 samples; a few steps (seconds, for the tests)",
    )
    p.add_argument("--json", default="benchmark-gpu.json")
    p.add_argument("--child", choices=list(SETTINGS), help=argparse.SUPPRESS)
    p.add_argument("--child-out", help=argparse.SUPPRESS)
    p.add_argument("--child-budget-s", type=float, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.tiny:
        given = set(argv or [])
        for key, value in TINY.items():
            if f"--{key.replace('_', '-')}" not in given:
                setattr(args, key, value)
    for name in ("sizes", "samples"):
        bad = [v for v in getattr(args, name) if v < 1]
        if bad:
            p.error(f"--{name} must be positive integers, got {bad[0]}")
    for name in ("chunk", "repeats", "target_s", "budget_s"):
        if getattr(args, name) <= 0:
            p.error(f"--{name.replace('_', '-')} must be positive, got {getattr(args, name)}")
    return args


# --- the parent: one child process per setting; no JAX here ------------------------------
def child_env(setting: str) -> dict:
    env = dict(os.environ)
    env["XLA_FLAGS"] = " ".join(f for f in (env.get("XLA_FLAGS", ""), SETTINGS[setting]) if f)
    env.setdefault("XLA_PYTHON_CLIENT_MEM_FRACTION", MEM_FRACTION)
    if (ROOT / "jaxshear" / "__init__.py").is_file():  # the source tree beside this script
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return env


def run_settings(args, argv) -> dict:
    share = args.budget_s / len(args.settings)
    out = {}
    for setting in args.settings:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "child.json"
            cmd = [
                sys.executable,
                str(Path(__file__).resolve()),
                *argv,
                "--child",
                setting,
                "--child-out",
                str(path),
                "--child-budget-s",
                str(share),
            ]
            sys.stdout.flush()
            t0 = time.perf_counter()
            try:
                proc = subprocess.run(
                    cmd,
                    env=child_env(setting),
                    stdout=None,
                    stderr=subprocess.PIPE,
                    text=True,
                    timeout=2 * share + 120,
                )
                rc, err = proc.returncode, proc.stderr
            except subprocess.TimeoutExpired as exc:
                rc, err = "timeout", exc.stderr or ""
                err = err.decode() if isinstance(err, bytes) else err
            result = json.loads(path.read_text()) if path.exists() else {"rows": []}
        result["returncode"] = rc
        result["wall_s"] = time.perf_counter() - t0
        result["stderr_tail"] = err[-4000:]
        if rc != 0:
            print(f"setting {setting}: child exited with {rc}:\n{err[-2000:]}", file=sys.stderr)
        out[setting] = result
    return out


def combine(args, results) -> dict:
    rows = [row for res in results.values() for row in res["rows"]]
    by_config = {}
    for row in rows:
        by_config.setdefault((row["N"], row["samples"]), []).append(row)
    for group in by_config.values():
        sums = {r["checksum"] for r in group if r.get("status") == "ok"}
        agree = len(sums) <= 1
        for r in group:
            if r.get("status") == "ok":
                r["checksums_agree"] = agree
    meta = {
        "preset": "gpu-tiny" if args.tiny else "gpu",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "caller_xla_flags": os.environ.get("XLA_FLAGS", ""),
        "setting_flags": {s: SETTINGS[s] for s in args.settings},
        "budget_s": args.budget_s,
        "target_s": args.target_s,
        "repeats": args.repeats,
        "chunk": args.chunk,
        "mode": args.mode,
        "bits": BITS,
        "lattice": "square",
        "disorder": "site",
        "io_modules": sorted(m for m in IO_MODULES if m in sys.modules),
    }
    settings = {s: {k: v for k, v in res.items() if k != "rows"} for s, res in results.items()}
    return {"meta": meta, "settings": settings, "rows": rows}


def print_summary(doc, settings) -> None:
    rows = doc["rows"]
    configs = sorted({(r["N"], r["samples"]) for r in rows})
    index = {(r["setting"], r["N"], r["samples"]): r for r in rows}
    print("\ncell-updates/s by setting (x: against default, same configuration)")
    print(f"{'N':>5} {'S':>6} " + " ".join(f"{s:>20}" for s in settings) + "  checksums")
    for n, s in configs:
        cells = []
        agree = ""
        for setting in settings:
            r = index.get((setting, n, s))
            base = index.get(("default", n, s))
            if r is None:
                cells.append(f"{'-':>20}")
            elif r["status"] != "ok":
                cells.append(f"{r['status']:>20}")
            else:
                ratio = ""
                if setting != "default" and base is not None and base["status"] == "ok":
                    ratio = f" x{r['cell_updates_per_s'] / base['cell_updates_per_s']:.2f}"
                cells.append(f"{r['cell_updates_per_s']:.3g}{ratio}".rjust(20))
                agree = "agree" if r["checksums_agree"] else "DIFFER"
        print(f"{n:5d} {s:6d} " + " ".join(cells) + f"  {agree}")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse(argv)
    if args.child:
        return child_main(args)
    results = run_settings(args, argv)
    doc = combine(args, results)
    print_summary(doc, args.settings)
    Path(args.json).write_text(json.dumps(doc, indent=1))
    print(f"wrote {args.json}")
    failed = [
        f"setting {s} (exit {r['returncode']})" for s, r in results.items() if r["returncode"]
    ]
    failed += [
        f"{r['setting']} N={r['N']} S={r['samples']}: {r['reason']}"
        for r in doc["rows"]
        if r["status"] == "error"
    ]
    if any(r.get("checksums_agree") is False for r in doc["rows"]):
        failed.append("checksums differ between settings")
    if failed:
        print("failed: " + "; ".join(failed), file=sys.stderr)
        return 1
    return 0


# --- the child: one setting, JAX started here --------------------------------------------
HEAD = (
    f"{'setting':12} {'N':>5} {'S':>6} {'steps':>5} {'cell-upd/s':>10} {'compile':>7} "
    f"{'init s':>6} {'call s':>7} {'MiB/smp':>7} {'est':>6} {'cbufs':>5} {'whl/cb':>6}"
)


def hlo_counts(text: str) -> dict:
    """Command buffers (``command_buffer`` computations) and while loops in an optimised
    HLO module's text, and the while loops that sit directly inside a command buffer."""
    comp_re = re.compile(r"^(?:ENTRY\s+)?%?([\w.\-]+)\s*[({]")
    current, counts = None, {"command_buffers": 0, "whiles": 0, "whiles_in_command_buffers": 0}
    for line in text.splitlines():
        if line and not line[0].isspace():
            m = comp_re.match(line)
            if m and line.rstrip().endswith("{"):
                current = m.group(1)
                if current.startswith("command_buffer"):
                    counts["command_buffers"] += 1
                continue
        if re.search(r"\swhile\(", line):
            counts["whiles"] += 1
            if current is not None and current.startswith("command_buffer"):
                counts["whiles_in_command_buffers"] += 1
    return counts


def pieces_for(per_device: int, fits: float | None) -> int:
    """The fewest equal pieces of ``per_device`` samples whose size is at most ``fits``
    (at least one sample a piece; None: no limit)."""
    if fits is None:
        return 1
    for m in range(1, per_device + 1):
        if per_device % m == 0 and per_device // m <= max(fits, 1):
            return m
    return per_device


def initial_state(model, ks, samples: int, pieces: int):
    """The initial state of samples 0..samples-1 (seed 0) on the kernels' devices, built
    in ``pieces`` equal pieces (each a multiple of the device count) written into one
    donated buffer: the same arrays as one call of the initial-state kernel, with the
    peak memory of the state plus one piece's kernel. Call inside ``jax.enable_x64``."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    from jaxshear import dynamics
    from jaxshear.ensemble import kernels

    sharding = ks["state_sharding"]
    ids_sharding = NamedSharding(sharding.field.mesh, P(kernels.SAMPLES))
    seed = jnp.int64(0)
    if pieces == 1:
        return ks["initial"](seed, jax.device_put(np.arange(samples), ids_sharding))
    if samples % pieces:
        raise ValueError(f"pieces must divide samples={samples}, got {pieces}")
    piece = samples // pieces
    shape = jax.eval_shape(ks["initial"], seed, jnp.arange(samples))
    axes = dynamics.batch_axes(model, shape)

    def put(full, part, at):
        return jax.tree.map(
            lambda f, q, ax: jax.lax.dynamic_update_slice_in_dim(f, q, at, ax), full, part, axes
        )

    zeros = jax.jit(
        lambda: jax.tree.map(lambda a: jnp.zeros(a.shape, a.dtype), shape), out_shardings=sharding
    )
    update = jax.jit(put, donate_argnums=0, out_shardings=sharding)
    state = zeros()
    for i in range(pieces):
        ids = jax.device_put(np.arange(i * piece, (i + 1) * piece), ids_sharding)
        state = update(state, ks["initial"](seed, ids), jnp.int64(i * piece))
    return state


def child_main(args) -> int:
    start = time.perf_counter()
    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax.sharding import NamedSharding
    from jax.sharding import PartitionSpec as P

    import jaxshear  # adds its XLA option to XLA_FLAGS; JAX starts its backend below
    from jaxshear.ensemble import kernels, memory

    devices = tuple(jax.devices())
    n_dev = len(devices)
    stats = devices[0].memory_stats() or {}
    if args.memory_limit is not None:
        limit, source = int(args.memory_limit), "--memory-limit"
    elif "bytes_limit" in stats:
        limit, source = int(stats["bytes_limit"]), "device bytes_limit"
    else:
        limit, source = memory.available_bytes(), "host available memory"
    budget = args.child_budget_s
    meta = {
        "setting": args.child,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "mem_fraction": os.environ.get("XLA_PYTHON_CLIENT_MEM_FRACTION"),
        "jaxshear": jaxshear.__version__,
        "jaxshear_path": str(Path(jaxshear.__file__).parent),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "devices": n_dev,
        "device_kind": devices[0].device_kind,
        "memory_limit_bytes": limit,
        "memory_limit_source": source,
        "budget_s": budget,
        "compilation_cache": os.environ.get("JAX_COMPILATION_CACHE_DIR"),
    }
    doc = {"meta": meta, "rows": []}

    def save():
        if args.child_out:
            Path(args.child_out).write_text(json.dumps(doc, indent=1))

    save()
    print(
        f"[{args.child}] JAX {jax.__version__}, {meta['backend']} ({meta['device_kind']}) x "
        f"{n_dev}, memory limit {memory.human_bytes(limit) if limit else 'unknown'} "
        f"({source}), XLA_FLAGS={meta['xla_flags']!r}",
        flush=True,
    )
    print(HEAD, flush=True)
    chunk = args.chunk
    i64 = jnp.int64  # called inside enable_x64 below

    def config(n, samples):
        model = jaxshear.model("square", "site", n, arithmetic=args.mode, bits=BITS)
        row = {"setting": args.child, "N": n, "samples": samples, "chunk": chunk}
        cells = n * n
        parts = memory.device_parts(model, chunk)
        est_chunk, est_init = parts["chunk"], parts["initial"]  # without the safety factor
        row["estimate_bytes_per_sample"] = est_chunk
        if samples % n_dev:
            return {**row, "status": "skipped", "reason": f"not a multiple of {n_dev} devices"}
        per_dev = samples // n_dev
        # one piece of the initial state: a divisor of the batch, a multiple of the devices
        room = None if limit is None else (INIT_FRACTION * limit) / est_init
        pieces = pieces_for(per_dev, room)
        piece = samples // pieces
        need = per_dev * est_chunk + (piece // n_dev) * est_init + memory.CHUNK_BYTES_FIXED
        row["estimate_bytes"] = need
        if limit is not None and need > limit:
            return {
                **row,
                "status": "skipped",
                "reason": f"needs about {memory.human_bytes(need)} per device by "
                f"jaxshear.ensemble.memory's estimate, more than the "
                f"{memory.human_bytes(limit)} limit ({source})",
            }
        ks = kernels.kernels(model, chunk, devices)
        mesh_sharding = ks["state_sharding"].field.mesh
        ids_sharding = NamedSharding(mesh_sharding, P(kernels.SAMPLES))
        with jax.enable_x64(True):
            s0 = i64(0)
            ids = jax.device_put(np.arange(samples, dtype=np.int64), ids_sharding)
            shape = jax.eval_shape(ks["initial"], s0, ids)
            spec = jax.tree.map(
                lambda a, sh: jax.ShapeDtypeStruct(a.shape, a.dtype, sharding=sh),
                shape,
                ks["state_sharding"],
            )
            t0 = time.perf_counter()
            compiled = ks["chunk"].lower(spec, s0, ids, i64(0), i64(chunk)).compile()
            row["compile_s"] = time.perf_counter() - t0
            mem = compiled.memory_analysis()
            total = (
                mem.argument_size_in_bytes
                + mem.output_size_in_bytes
                + mem.temp_size_in_bytes
                - mem.alias_size_in_bytes
            )
            row["bytes_per_sample"] = total / per_dev
            row["xla_chunk_bytes"] = total
            row.update(hlo_counts(compiled.as_text()))
            if limit is not None and total + (piece // n_dev) * est_init > limit:
                return {
                    **row,
                    "status": "skipped",
                    "reason": f"the compiled chunk needs {memory.human_bytes(total)} per device "
                    f"(XLA), more than the {memory.human_bytes(limit)} limit ({source})",
                }
            t0 = time.perf_counter()
            state = initial_state(model, ks, samples, pieces)
            jax.block_until_ready(state)
            row["init_s"] = time.perf_counter() - t0
            row["init_pieces"] = pieces
            # two steps: the checksum (records and field; the same under every setting); the
            # first call of the executable also builds its command buffers
            t0 = time.perf_counter()
            state, out = compiled(state, s0, ids, i64(0), i64(2))
            total_rec = sum(int(jnp.sum(v)) for _, v in sorted(out.items()))
            row["checksum"] = f"{total_rec}:{int(jnp.sum(state.field.astype(jnp.int64)))}"
            row["first_call_s"] = time.perf_counter() - t0
            t = 2

            def run(k):
                nonlocal state, t
                t0 = time.perf_counter()
                left = k
                while left:
                    m = min(left, chunk)
                    state, out = compiled(state, s0, ids, i64(t), i64(m))
                    t, left = t + m, left - m
                jax.block_until_ready((state, out))
                return time.perf_counter() - t0

            run(1)
            k, wall = 1, run(1)
            for _ in range(4):  # grow k until a call group takes about target_s
                if wall >= 0.5 * args.target_s:
                    break
                k = max(k + 1, int(k * args.target_s / max(wall, 1e-6)))
                wall = run(k)
            one, two = [], []
            for _ in range(args.repeats):
                one.append(run(k))
                two.append(run(2 * k))
            w1, w2 = statistics.median(one), statistics.median(two)
            per_step = (w2 - w1) / k
            if w2 - w1 < 0.2 * w2:  # noise comparable to the work: use the whole call group
                per_step = w2 / (2 * k)
            row.update(
                status="ok",
                steps=k,
                step_s=per_step,
                call_s=max(w1 - per_step * k, 0.0) / -(-k // chunk),
                cell_updates_per_s=cells * samples / per_step,
                step_walls_k=one,
                step_walls_2k=two,
            )
            del state, out
        return row

    last = 0.0
    for n in args.sizes:
        for samples in args.samples:
            t_start = time.perf_counter()
            elapsed = t_start - start
            if budget is not None and elapsed + last > budget:
                row = {
                    "setting": args.child,
                    "N": n,
                    "samples": samples,
                    "status": "skipped",
                    "reason": f"time budget: {elapsed:.0f} s used of {budget:.0f} s, the last "
                    f"configuration took {last:.0f} s",
                }
            else:
                try:
                    row = config(n, samples)
                except Exception as exc:  # out of memory, or a backend failure: recorded
                    text = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
                    oom = "RESOURCE_EXHAUSTED" in str(exc) or "out of memory" in str(exc)
                    row = {
                        "setting": args.child,
                        "N": n,
                        "samples": samples,
                        "status": "skipped" if oom else "error",
                        "reason": text,
                    }
                last = time.perf_counter() - t_start
            row["config_s"] = time.perf_counter() - t_start
            doc["rows"].append(row)
            save()
            print_row(row)
    meta["wall_s"] = time.perf_counter() - start
    meta["io_modules"] = sorted(m for m in IO_MODULES if m in sys.modules)
    save()
    return 0


def print_row(r) -> None:
    head = f"{r['setting']:12} {r['N']:5d} {r['samples']:6d}"
    if r["status"] != "ok":
        print(f"{head} {r['status']}: {r['reason']}", flush=True)
        return
    print(
        f"{head} {r['steps']:5d} {r['cell_updates_per_s']:10.3g} {r['compile_s']:7.2f} "
        f"{r['init_s']:6.2f} {r['call_s']:7.4f} {r['bytes_per_sample'] / 2**20:7.3f} "
        f"{r['estimate_bytes_per_sample'] / 2**20:6.3f} {r['command_buffers']:5d} "
        f"{r['whiles_in_command_buffers']:3d}/{r['whiles']:<2d}",
        flush=True,
    )


if __name__ == "__main__":
    sys.exit(main())
