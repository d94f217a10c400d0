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

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import run_scenes, scratch_output  # noqa: E402

SCENES = [
    "aging_square_site",
    "aging_tilted_site",
    "aging_hierarchical",
    "aging_density_correlation",
]


def smoke(scene):
    """The same scene at tiny sizes and lengths, for the test suite."""
    sizes = (4, 8) if scene.lattice == "hierarchical" else (8, 12)
    return scene.replace(sizes=sizes, samples=3, t_over_N=6.0, aging={"t_over_N": [0.5, 2.0]})


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=SCENES, default=SCENES)
    p.add_argument("--smoke", action="store_true", help="tiny sizes, into scratch")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/)")
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    out = scratch_output(args.out, "aging") if args.smoke else (args.out or HERE / "results")
    return run_scenes(HERE, args.only, out, smoke if args.smoke else None, args.checkpoint_minutes)


if __name__ == "__main__":
    sys.exit(main())
