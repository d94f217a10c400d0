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
import json
import sys
import time
from pathlib import Path

import jaxshear

jaxshear.use_cpu_cores()

import jax  # noqa: E402

from jaxshear.runner import Checkpointing, run  # noqa: E402

HERE = Path(__file__).resolve().parent
SCENES = ["fig2_fig3", "fig4", "variant_square_bond", "variant_tilted_site", "variant_tilted_bond"]


def smoke(scene: jaxshear.Scene) -> jaxshear.Scene:
    """The same scene at tiny sizes and lengths (seconds), for the test suite."""
    sizes = (16,) if len(scene.sizes) == 1 else (8, 12)
    snaps, samples = {}, 3
    if scene.snapshots.steps:
        snaps = {"steps": [10, 60], "samples": list(scene.snapshots.samples)}
        samples = max(samples, max(scene.snapshots.samples) + 1)
    if scene.steps is not None:
        return scene.replace(sizes=sizes, samples=samples, steps=60, snapshots=snaps)
    return scene.replace(sizes=sizes, samples=samples, t_over_N=6.0, snapshots=snaps)


def finished(out: Path, scene: jaxshear.Scene) -> bool:
    if not out.exists():
        return False
    try:
        ds = jaxshear.open_result(out)
    except (OSError, ValueError):
        return False
    return not ds.attrs.get("partial") and jaxshear.scene_of(ds) == scene


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=SCENES, default=SCENES)
    p.add_argument("--smoke", action="store_true", help="tiny sizes (seconds)")
    p.add_argument("--out", type=Path, default=HERE / "results")
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    timings = args.out / "timings.json"
    log = json.loads(timings.read_text()) if timings.exists() else []
    for name in args.only:
        scene = jaxshear.Scene.from_toml(HERE / f"{name}.toml")
        if args.smoke:
            scene = smoke(scene)
        out = args.out / f"{name}.nc"
        if finished(out, scene):
            print(f"{name}: done already ({out})")
            continue
        resume = out.with_name(out.name + ".ckpt").joinpath("manifest.json").exists()
        print(f"{name}: {'resuming' if resume else 'starting'} -> {out}", flush=True)
        t0 = time.perf_counter()
        run(
            scene,
            output=out,
            resume=resume,
            progress=None,
            checkpoint=Checkpointing(every_minutes=args.checkpoint_minutes),
            log=lambda m: print(f"  {m}", flush=True),
        )
        wall = time.perf_counter() - t0
        log.append(
            {
                "scene": name,
                "smoke": args.smoke,
                "resumed": resume,
                "wall_s": round(wall, 1),
                "devices": jax.device_count(),
            }
        )
        timings.write_text(json.dumps(log, indent=1))
        print(f"{name}: {wall:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
