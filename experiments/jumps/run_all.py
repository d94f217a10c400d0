"""Run the scene of the band's walls and jumps in parts (resumable: run it again).

python experiments/jumps/run_all.py           # every part, into results/
python experiments/jumps/run_all.py --smoke   # tiny sizes, into out/smoke/jumps/

Each (size, sample range) is a part run as its own resumable run into ``results/parts/``;
when all are there they are merged into ``results/walls.nc``. The analysis plan is
docs/plans.md, section 4.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import parts_main  # noqa: E402

JOBS = [("walls", 64, 1), ("walls", 128, 1), ("walls", 256, 1)]


def smoke(scene):
    """The same scene at tiny sizes and lengths, for the test suite."""
    return scene.replace(
        sizes=tuple(smoke.sizes[n] for n in scene.sizes),
        samples=(2,) * len(scene.sizes),
        t_over_N=20.0,
    )


smoke.sizes = {64: 8, 128: 10, 256: 12}


def main(argv=None) -> int:
    return parts_main(HERE, "jumps", JOBS, smoke, __doc__, argv)


if __name__ == "__main__":
    sys.exit(main())
