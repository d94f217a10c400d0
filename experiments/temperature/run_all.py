"""Run the paired finite-temperature scenes in parts (resumable: run it again to continue).

python experiments/temperature/run_all.py                  # every part, into results/
python experiments/temperature/run_all.py --sizes 64 128   # only the parts of these sizes
python experiments/temperature/run_all.py --only paired_T0p2 anneal_T0
python experiments/temperature/run_all.py --smoke          # tiny sizes, into out/smoke/temperature/

Each (scene, size, sample range) is a part that finishes within one stretch of machine
time, run as its own resumable run into ``results/parts/`` and committed when finished; a
scene whose parts are all there is merged into ``results/NAME.nc`` and its parts removed.
The parts run in the order of the issue's priorities: the temperature grid at
N <= 256, N = 512, then the annealing scenes. The analysis plan is docs/plans.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import parts_main  # noqa: E402

GRID = sorted(p.stem for p in HERE.glob("paired_T*.toml"))
ANNEAL = sorted(p.stem for p in HERE.glob("anneal_T*.toml"))
AT_512 = ("paired_T0", "paired_T0p2", "paired_T0p25", "paired_T0p35", "paired_T0p45")
# (scene, size, sample ranges of that size), in the order they run
JOBS = (
    [(name, n, 1) for n in (64, 128) for name in GRID]
    + [(name, 256, 1) for name in GRID]
    + [(name, 512, 2) for name in AT_512]
    + [(name, n, 1) for n in (64, 128) for name in ANNEAL]
)


def smoke(scene):
    """The same scene at tiny sizes and lengths, for the test suite."""
    return scene.replace(
        sizes=tuple(smoke.sizes[n] for n in scene.sizes),
        samples=(2,) * len(scene.sizes),
        t_over_N=10.0,
    )


smoke.sizes = {64: 6, 128: 8, 256: 10, 512: 12}


def main(argv=None) -> int:
    return parts_main(HERE, "temperature", JOBS, smoke, __doc__, argv)


if __name__ == "__main__":
    sys.exit(main())
