"""Run the hierarchical-lattice scenes (resumable: run it again to continue).

python experiments/hierarchical/run_all.py          # every scene, into results/ beside it
python experiments/hierarchical/run_all.py --smoke  # tiny sizes, into out/smoke/hierarchical/

A smoke run (tiny sizes, about half a minute on 2 cores; the tests run it) writes into
out/smoke/hierarchical/ at the repository's root (git-ignored) or the folder given by
--out, never into results/ or docs/: it refuses those.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jaxshear

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import run_parts, run_scenes, scratch_output  # noqa: E402

SCENES = ["hier_b2s2", "hier_b3s2", "hier_b2s3"]

# issue 28's long scene, run in parts (scene, size, sample ranges of that size): each part
# its own resumable run into results/parts/, merged into results/NAME.nc when all are there
LONG = [("hier_late", n, 1) for n in (16, 32, 64, 128, 256, 512)]
LONG_NAMES = sorted({j[0] for j in LONG})


def smoke(scene):
    sizes = scene.sizes[:3]
    return scene.replace(sizes=sizes, samples=[4] * len(sizes), t_over_N=30.0)


def smoke_long(scene):
    """A long scene at tiny sizes and lengths, for the test suite."""
    sizes = tuple(smoke_long.sizes[n] for n in scene.sizes)
    return scene.replace(sizes=sizes, samples=(3,) * len(sizes), t_over_N=6.0)


smoke_long.sizes = {16: 4, 32: 8, 64: 16, 128: 32, 256: 64, 512: 128}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = SCENES + LONG_NAMES
    p.add_argument("--only", nargs="+", choices=names, default=names)
    p.add_argument("--sizes", nargs="+", type=int, help="of the long scenes, these sizes only")
    p.add_argument("--smoke", action="store_true", help="tiny sizes, into scratch")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/)")
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    out = scratch_output(args.out, "hierarchical") if args.smoke else (args.out or HERE / "results")
    whole = [n for n in args.only if n in SCENES]
    status = 0
    if whole:
        status = run_scenes(
            HERE, whole, out, smoke if args.smoke else None, args.checkpoint_minutes
        )
    jobs = [j for j in LONG if j[0] in args.only and (args.sizes is None or j[1] in args.sizes)]
    if args.smoke:
        jobs = [(name, smoke_long.sizes[n], k) for name, n, k in jobs]
    if jobs:
        jaxshear.use_cpu_cores()  # (run_scenes does it too)
        long = smoke_long if args.smoke else None
        status = max(status, run_parts(HERE, jobs, out, long, args.checkpoint_minutes))
    return status


if __name__ == "__main__":
    sys.exit(main())
