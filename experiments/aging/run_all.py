"""Run the aging scenes (resumable: run it again to continue).

    python experiments/aging/run_all.py                    # every scene, into results/
    python experiments/aging/run_all.py --only aging_tilted_site
    python experiments/aging/run_all.py --smoke            # tiny sizes, into out/smoke/aging/

Each scene checkpoints beside its output every few minutes; a rerun resumes it where it
stopped (bit for bit) and a finished scene is not run again. A smoke run (tiny sizes, a
few seconds) never writes into results/ or docs/. Timings go to ``timings.json`` beside
the outputs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jaxshear

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import run_parts, run_scenes, scratch_output  # noqa: E402

SCENES = [
    "aging_square_site",
    "aging_tilted_site",
    "aging_hierarchical",
    "aging_density_correlation",
]

# issue 28's long scene, run in parts (scene, size, sample ranges of that size): each part
# its own resumable run into results/parts/, merged into results/NAME.nc when all are there
LONG = [("aging_long", 64, 1), ("aging_long", 128, 2), ("aging_long_N256", 256, 2)]
LONG_NAMES = sorted({j[0] for j in LONG})


def smoke(scene):
    """The same scene at tiny sizes and lengths, for the test suite."""
    sizes = (4, 8) if scene.lattice == "hierarchical" else (8, 12)
    return scene.replace(sizes=sizes, samples=3, t_over_N=6.0, aging={"t_over_N": [0.5, 2.0]})


def smoke_long(scene):
    """A long scene at tiny sizes and lengths, for the test suite."""
    sizes = tuple(smoke_long.sizes[n] for n in scene.sizes)
    return scene.replace(
        sizes=sizes, samples=(3,) * len(sizes), t_over_N=6.0, aging={"t_over_N": [0.5, 2.0]}
    )


smoke_long.sizes = {64: 8, 128: 12, 256: 10}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = SCENES + LONG_NAMES
    p.add_argument("--only", nargs="+", choices=names, default=names)
    p.add_argument("--sizes", nargs="+", type=int, help="of the long scenes, these sizes only")
    p.add_argument("--smoke", action="store_true", help="tiny sizes, into scratch")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/)")
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    out = scratch_output(args.out, "aging") if args.smoke else (args.out or HERE / "results")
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
