"""Run the scenes of the old cells in parts (resumable: run it again to continue).

python experiments/ages/run_all.py           # every part, into results/
python experiments/ages/run_all.py --smoke   # tiny sizes, into out/smoke/ages/

Each (scene, sample range) is a part run as its own resumable run into
``results/parts/``; a scene whose parts are all there is merged into
``results/NAME.nc``. The analysis plan is docs/plans.md, section 5.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import parts_main  # noqa: E402

JOBS = [("ages_N256", 256, 2), ("ages_N512", 512, 4)]


def smoke(scene):
    """The same scene at tiny sizes and lengths, for the test suite."""
    return scene.replace(
        sizes=tuple(smoke.sizes[n] for n in scene.sizes),
        samples=(8,),
        t_over_N=40.0,
        snapshots=scene.snapshots.__class__(
            t_over_N=(10.0, 40.0), samples=scene.snapshots.samples, last_refresh=True
        ),
    )


smoke.sizes = {256: 12, 512: 16}


def main(argv=None) -> int:
    return parts_main(HERE, "ages", JOBS, smoke, __doc__, argv)


if __name__ == "__main__":
    sys.exit(main())
