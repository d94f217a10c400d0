"""Run a folder's scene files, resumably, and keep smoke runs away from committed results
(shared by the experiment scripts).

A finished scene is not run again; a stopped or killed one resumes from its checkpoint;
each run's wall time is appended to ``timings.json`` in the output folder. Smoke and quick
runs write under ``out/smoke/`` (git-ignored) unless given another folder, and never into
a folder of committed results (:data:`COMMITTED`).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import NoReturn

import jaxshear

jaxshear.use_cpu_cores()

import jax  # noqa: E402

from jaxshear.checkpoint import CheckpointError  # noqa: E402
from jaxshear.runner import Checkpointing, RunError, run  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCRATCH = ROOT / "out" / "smoke"
# the folders whose files are committed results of long runs (or documents made from them)
COMMITTED = (
    ROOT / "docs",
    ROOT / "experiments" / "paper" / "results",
    ROOT / "experiments" / "hierarchical" / "results",
)


def shown(value, limit: int = 80) -> str:
    """``value`` as text for a message, cut to ``limit`` characters."""
    text = str(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def refuse(message: str) -> NoReturn:
    """Print a one-line error on stderr and exit with status 2."""
    print(f"error: {message}", file=sys.stderr, flush=True)
    raise SystemExit(2)


def committed_folder(path: Path) -> Path | None:
    """The folder of :data:`COMMITTED` that ``path`` is or lies in, else None."""
    p = Path(path).expanduser().resolve()
    for folder in COMMITTED:
        folder = folder.resolve()
        if p == folder or folder in p.parents:
            return folder
    return None


def scratch_output(out: Path | None, name: str, mode: str = "--smoke") -> Path:
    """The output folder of a smoke or quick run: ``out`` if given, else
    ``out/smoke/NAME``; refuses (exit 2) a folder of committed results."""
    if out is None:
        return SCRATCH / name
    folder = committed_folder(out)
    if folder is not None:
        refuse(
            f"--out {shown(out)}: a {mode} run may not write into "
            f"{shown(folder.relative_to(ROOT.resolve()))}/ (committed results); "
            f"leave --out out to write into out/smoke/{name}/"
        )
    return Path(out)


def finished(out: Path, scene: jaxshear.Scene) -> bool:
    if not out.exists():
        return False
    try:
        ds = jaxshear.open_result(out)
    except (OSError, ValueError):
        return False
    return not ds.attrs.get("partial") and jaxshear.scene_of(ds) == scene


def run_scenes(folder: Path, names, out: Path, smoke=None, checkpoint_minutes=5.0) -> int:
    """Run ``folder/NAME.toml`` for each name into ``out/NAME.nc`` (``smoke``: a function
    that shrinks a scene to seconds, for the tests). A scene that cannot run (a checkpoint
    of another scene beside its output, a run of it already going) gets a one-line error
    and the others still run; returns 2 if any could not, else 0."""
    out.mkdir(parents=True, exist_ok=True)
    timings = out / "timings.json"
    log = json.loads(timings.read_text()) if timings.exists() else []
    status = 0
    for name in names:
        scene = jaxshear.Scene.from_toml(folder / f"{name}.toml")
        if smoke is not None:
            scene = smoke(scene)
        path = out / f"{name}.nc"
        if finished(path, scene):
            print(f"{name}: done already ({path})")
            continue
        ckpt = path.with_name(path.name + ".ckpt")
        resume = ckpt.joinpath("manifest.json").exists()
        print(f"{name}: {'resuming' if resume else 'starting'} -> {path}", flush=True)
        t0 = time.perf_counter()
        try:
            run(
                scene,
                output=path,
                resume=resume,
                progress=None,
                checkpoint=Checkpointing(every_minutes=checkpoint_minutes),
                log=lambda m: print(f"  {m}", flush=True),
            )
        except (RunError, CheckpointError) as e:
            advice = f"; delete {ckpt} to run this scene afresh" if resume else ""
            print(f"error: {name}: not run: {e}{advice}", file=sys.stderr, flush=True)
            status = 2
            continue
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
    return status
