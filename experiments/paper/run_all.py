"""Run the scenes that reproduce PRL 84, 3851 (resumable: run it again to continue).

    python experiments/paper/run_all.py              # every scene, into results/ beside it
    python experiments/paper/run_all.py --only fig4  # one scene
    python experiments/paper/run_all.py --smoke      # tiny sizes, seconds (the tests run it)

Each scene checkpoints beside its output every few minutes; killed or stopped, a rerun
resumes it where it stopped (bit-for-bit), and a finished scene is not run again. The
wall time of every run is appended to ``timings.json`` in the output folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import run_scenes  # noqa: E402

SCENES = ["fig2_fig3", "fig4", "variant_square_bond", "variant_tilted_site", "variant_tilted_bond"]


def smoke(scene):
    """The same scene at tiny sizes and lengths (seconds), for the test suite."""
    sizes = (16,) if len(scene.sizes) == 1 else (8, 12)
    snaps, samples = {}, 3
    if scene.snapshots.steps:
        snaps = {"steps": [10, 60], "samples": list(scene.snapshots.samples)}
        samples = max(samples, max(scene.snapshots.samples) + 1)
    if scene.steps is not None:
        return scene.replace(sizes=sizes, samples=samples, steps=60, snapshots=snaps)
    return scene.replace(sizes=sizes, samples=samples, t_over_N=6.0, snapshots=snaps)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=SCENES, default=SCENES)
    p.add_argument("--smoke", action="store_true", help="tiny sizes (seconds)")
    p.add_argument("--out", type=Path, default=HERE / "results")
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    run_scenes(HERE, args.only, args.out, smoke if args.smoke else None, args.checkpoint_minutes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
