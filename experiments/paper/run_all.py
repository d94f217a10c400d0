"""Run the scenes that reproduce PRL 84, 3851 (resumable: run it again to continue).

    python experiments/paper/run_all.py              # every scene, into results/ beside it
    python experiments/paper/run_all.py --only fig4  # one scene
    python experiments/paper/run_all.py --smoke      # tiny sizes, into out/smoke/paper/

A smoke run (tiny sizes, about half a minute on 2 cores; the tests run it) writes into
out/smoke/paper/ at the repository's root (git-ignored) or the folder given by --out,
never into results/ or docs/: it refuses those.

Each scene checkpoints beside its output every few minutes; killed or stopped, a rerun
resumes it where it stopped (bit-for-bit), and a finished scene is not run again; a scene
whose output has beside it the checkpoint of another scene is not run (one line says
which folder to delete). The wall time of every run is appended to ``timings.json`` in
the output folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import run_scenes, scratch_output  # noqa: E402

SCENES = ["fig2_fig3", "fig4", "variant_square_bond", "variant_tilted_site", "variant_tilted_bond"]


def smoke(scene):
    """The same scene at tiny sizes and lengths (a few seconds), for the test suite."""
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
    p.add_argument("--smoke", action="store_true", help="tiny sizes (half a minute), into scratch")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: results/ beside this script; with --smoke, "
        "out/smoke/paper/ at the repository's root)",
    )
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    if args.smoke:
        out = scratch_output(args.out, "paper")
    else:
        out = HERE / "results" if args.out is None else args.out
    return run_scenes(HERE, args.only, out, smoke if args.smoke else None, args.checkpoint_minutes)


if __name__ == "__main__":
    sys.exit(main())
