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

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import parts_main  # noqa: E402

SCENES = [
    "aging_square_site",
    "aging_tilted_site",
    "aging_hierarchical",
    "aging_density_correlation",
]

# issue 28's long scene, run in parts (scene, size, sample ranges of that size): each part
# its own resumable run into results/parts/, merged into results/NAME.nc when all are there
LONG = [("aging_long", 64, 1), ("aging_long", 128, 2), ("aging_long_N256", 256, 2)]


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
    return parts_main(
        HERE, "aging", LONG, smoke_long, __doc__, argv, whole=SCENES, whole_smoke=smoke
    )


if __name__ == "__main__":
    sys.exit(main())
