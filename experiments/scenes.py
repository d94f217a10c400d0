"""Run a folder's scene files, resumably (shared by the experiment scripts).

A finished scene is not run again; a stopped or killed one resumes from its checkpoint;
each run's wall time is appended to ``timings.json`` in the output folder.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import jaxshear

jaxshear.use_cpu_cores()

import jax  # noqa: E402

from jaxshear.runner import Checkpointing, run  # noqa: E402


def finished(out: Path, scene: jaxshear.Scene) -> bool:
    if not out.exists():
        return False
    try:
        ds = jaxshear.open_result(out)
    except (OSError, ValueError):
        return False
    return not ds.attrs.get("partial") and jaxshear.scene_of(ds) == scene


def run_scenes(folder: Path, names, out: Path, smoke=None, checkpoint_minutes=5.0) -> None:
    """Run ``folder/NAME.toml`` for each name into ``out/NAME.nc`` (``smoke``: a function
    that shrinks a scene to seconds, for the tests)."""
    out.mkdir(parents=True, exist_ok=True)
    timings = out / "timings.json"
    log = json.loads(timings.read_text()) if timings.exists() else []
    for name in names:
        scene = jaxshear.Scene.from_toml(folder / f"{name}.toml")
        if smoke is not None:
            scene = smoke(scene)
        path = out / f"{name}.nc"
        if finished(path, scene):
            print(f"{name}: done already ({path})")
            continue
        resume = path.with_name(path.name + ".ckpt").joinpath("manifest.json").exists()
        print(f"{name}: {'resuming' if resume else 'starting'} -> {path}", flush=True)
        t0 = time.perf_counter()
        run(
            scene,
            output=path,
            resume=resume,
            progress=None,
            checkpoint=Checkpointing(every_minutes=checkpoint_minutes),
            log=lambda m: print(f"  {m}", flush=True),
        )
        wall = time.perf_counter() - t0
        log.append(
            {
                "scene": name,
                "smoke": smoke is not None,
                "resumed": resume,
                "wall_s": round(wall, 1),
                "devices": jax.device_count(),
            }
        )
        timings.write_text(json.dumps(log, indent=1))
        print(f"{name}: {wall:.0f} s", flush=True)
