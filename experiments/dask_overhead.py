"""What the Dask path costs against one process: the same scene run by ``jaxshear run``
(one process, every core) and by ``jaxshear run --workers W`` (a local cluster of W worker
processes sharing the cores), alternately, in fresh processes, wall time and CPU time of
the whole command (start, compile, run, merge, write), and the two outputs compared bit for
bit. A benchmark, not a test: it prints a table and writes JSON.

    python experiments/dask_overhead.py [--scenes 1min,10min] [--workers 2] [--repeat 1]
        [--json docs/dask-overhead.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# Square lattice, site disorder, exact; sizes and lengths chosen to take about 1 and 10
# minutes in one process on this project's 2-core machine.
SCENES = {
    "1min": """\
name = "ov1"
sizes = [128, 256]
samples = [32, 16]
seed = 7
t_over_N = 600.0
""",
    "10min": """\
name = "ov10"
sizes = [256, 512]
samples = [32, 16]
seed = 7
t_over_N = 1000.0
""",
}


def timed(cmd: list[str]) -> dict:
    """Wall and CPU seconds (the command and its children) of a command run to its end."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu}


def same_data(a: Path, b: Path) -> bool:
    import xarray as xr

    with xr.open_dataset(a) as x, xr.open_dataset(b) as y:
        if set(x.variables) != set(y.variables):
            return False
        for v in x.variables:
            p, q = x[v].values, y[v].values
            if p.shape != q.shape or not np.array_equal(p, q, equal_nan=p.dtype.kind == "f"):
                return False
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="1min,10min")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    exe = [sys.executable, "-m", "jaxshear", "run"]
    rows = []
    work = Path(tempfile.mkdtemp(prefix="jaxshear-dask-overhead-"))
    try:
        for name in args.scenes.split(","):
            toml = work / f"{name}.toml"
            toml.write_text(SCENES[name])
            for r in range(args.repeat):
                outs = {}
                for mode in ("one process", f"--workers {args.workers}"):
                    out = work / f"{name}-{r}-{mode.replace(' ', '_')}.nc"
                    cmd = [*exe, str(toml), "-o", str(out), "--quiet", "--no-plot"]
                    if mode.startswith("--workers"):
                        cmd += ["--workers", str(args.workers)]
                    row = {"scene": name, "mode": mode, "repeat": r, **timed(cmd)}
                    outs[mode] = out
                    rows.append(row)
                    print(
                        f"{name:6s} {mode:14s} wall {row['wall_s']:8.1f} s  "
                        f"CPU {row['cpu_s']:8.1f} s",
                        flush=True,
                    )
                a, b = outs.values()
                equal = same_data(a, b)
                rows[-1]["identical_to_one_process"] = equal
                rows[-1]["wall_ratio"] = rows[-1]["wall_s"] / rows[-2]["wall_s"]
                rows[-1]["cpu_ratio"] = rows[-1]["cpu_s"] / rows[-2]["cpu_s"]
                print(
                    f"{name:6s} ratio Dask / one process: wall {rows[-1]['wall_ratio']:.3f}, "
                    f"CPU {rows[-1]['cpu_ratio']:.3f}; data and coordinates identical: {equal}",
                    flush=True,
                )
                for out in outs.values():
                    out.unlink()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        meta = {
            "machine": platform.machine(),
            "cores": len(os.sched_getaffinity(0)),
            "python": platform.python_version(),
            "scenes": {k: SCENES[k] for k in args.scenes.split(",")},
            "workers": args.workers,
        }
        Path(args.json).write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
