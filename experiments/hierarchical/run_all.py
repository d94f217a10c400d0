"""Run the hierarchical-lattice scenes (resumable: run it again to continue).

python experiments/hierarchical/run_all.py          # every scene, into results/ beside it
python experiments/hierarchical/run_all.py --smoke  # tiny sizes, into out/smoke/hierarchical/

A smoke run (tiny sizes, about half a minute on 2 cores; the tests run it) writes into
out/smoke/hierarchical/ at the repository's root (git-ignored) or the folder given by
--out, never into results/ or docs/: it refuses those.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import parts_main  # noqa: E402

SCENES = ["hier_b2s2", "hier_b3s2", "hier_b2s3"]

# issue 28's long scene, run in parts (scene, size, sample ranges of that size): each part
# its own resumable run into results/parts/, merged into results/NAME.nc when all are there
LONG = [("hier_late", n, 1) for n in (16, 32, 64, 128, 256, 512)]


def smoke(scene):
    sizes = scene.sizes[:3]
    return scene.replace(sizes=sizes, samples=[4] * len(sizes), t_over_N=30.0)


def smoke_long(scene):
    """A long scene at tiny sizes and lengths, for the test suite."""
    sizes = tuple(smoke_long.sizes[n] for n in scene.sizes)
    return scene.replace(sizes=sizes, samples=(3,) * len(sizes), t_over_N=6.0)


smoke_long.sizes = {16: 4, 32: 8, 64: 16, 128: 32, 256: 64, 512: 128}


def main(argv=None) -> int:
    return parts_main(
        HERE, "hierarchical", LONG, smoke_long, __doc__, argv, whole=SCENES, whole_smoke=smoke
    )


if __name__ == "__main__":
    sys.exit(main())
