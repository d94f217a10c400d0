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

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import run_scenes, scratch_output  # noqa: E402

SCENES = ["hier_b2s2", "hier_b3s2", "hier_b2s3"]


def smoke(scene):
    sizes = scene.sizes[:3]
    return scene.replace(sizes=sizes, samples=[4] * len(sizes), t_over_N=30.0)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=SCENES, default=SCENES)
    p.add_argument("--smoke", action="store_true", help="tiny sizes (half a minute), into scratch")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/ beside this script; with --smoke, "
        "out/smoke/hierarchical/ at the repository's root)",
    )
    args = p.parse_args(argv)
    if args.smoke:
        out = scratch_output(args.out, "hierarchical")
    else:
        out = HERE / "results" if args.out is None else args.out
    return run_scenes(HERE, args.only, out, smoke if args.smoke else None)


if __name__ == "__main__":
    sys.exit(main())
