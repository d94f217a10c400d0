"""Give one size of a finished result more samples, in place (resumable: run it again).

    python experiments/paper/add_samples.py fig2_fig3 512 16

runs samples 8..15 of N = 512 as a checkpointed part beside results/fig2_fig3.nc and
rewrites that file as a single run with 16 samples at N = 512 would have written it (see
jaxshear.runs.merging.add_samples); then set that size's count in the scene file to match, so
that run_all.py finds the scene done.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jaxshear

jaxshear.use_cpu_cores()

from jaxshear.runs.merging import add_samples  # noqa: E402
from jaxshear.runs.runner import Checkpointing  # noqa: E402

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("name", help="scene name (results/NAME.nc)")
    p.add_argument("size", type=int)
    p.add_argument("total", type=int, help="samples wanted for that size")
    p.add_argument("--results", type=Path, default=HERE / "results")
    args = p.parse_args(argv)
    ds = add_samples(
        args.results / f"{args.name}.nc",
        args.size,
        args.total,
        checkpoint=Checkpointing(every_minutes=5.0),
        log=lambda m: print(f"  {m}", flush=True),
    )
    if ds.attrs.get("partial"):
        print("stopped early: run again to resume")
        return 1
    print(f"{args.name}: size {args.size} now has {args.total} samples")
    return 0


if __name__ == "__main__":
    sys.exit(main())
