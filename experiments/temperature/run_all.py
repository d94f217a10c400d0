"""Run the finite-temperature scenes (resumable: run it again to continue).

python experiments/temperature/run_all.py              # every scene, into results/
python experiments/temperature/run_all.py --only temp_T0p1
python experiments/temperature/run_all.py --smoke      # tiny sizes, into out/smoke/temperature/
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from scenes import run_scenes, scratch_output  # noqa: E402

SCENES = sorted(p.stem for p in HERE.glob("temp_T*.toml"))


def smoke(scene):
    """The same scene at tiny sizes and lengths, for the test suite."""
    return scene.replace(sizes=(8, 12), samples=2, t_over_N=20.0, aging={"t_over_N": [1.0, 5.0]})


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=SCENES, default=SCENES)
    p.add_argument("--smoke", action="store_true", help="tiny sizes, into scratch")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/)")
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    out = scratch_output(args.out, "temperature") if args.smoke else (args.out or HERE / "results")
    return run_scenes(HERE, args.only, out, smoke if args.smoke else None, args.checkpoint_minutes)


if __name__ == "__main__":
    sys.exit(main())
