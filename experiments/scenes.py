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
from jaxshear.files.checkpoint import CheckpointError
from jaxshear.runs.runner import Checkpointing, RunError, run

ROOT = Path(__file__).resolve().parent.parent
SCRATCH = ROOT / "out" / "smoke"
# the folders whose files are committed results of long runs (or documents made from them)
COMMITTED = (
    ROOT / "docs",
    ROOT / "experiments" / "paper" / "results",
    ROOT / "experiments" / "hierarchical" / "results",
    ROOT / "experiments" / "aging" / "results",
    ROOT / "experiments" / "temperature" / "results",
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


def _relative(folder: Path) -> str:
    return shown(folder.resolve().relative_to(ROOT.resolve()))


def scratch_output(out: Path | None, name: str, mode: str = "--smoke") -> Path:
    """The output folder of a smoke or quick run: ``out`` if given, else
    ``out/smoke/NAME``; refuses (exit 2) a folder of committed results."""
    if out is None:
        return SCRATCH / name
    folder = committed_folder(out)
    if folder is not None:
        refuse(
            f"--out {shown(out)}: a {mode} run may not write into {_relative(folder)}/ "
            f"(committed results); leave --out out to write into out/smoke/{name}/"
        )
    return Path(out)


def figures_output(results: Path, docs: Path | None, name: str) -> Path:
    """Where the figures of ``results`` go (``make_figures.py --docs``): ``docs`` if
    given, else ``docs/NAME/`` for the committed ``experiments/NAME/results/`` and
    ``RESULTS/docs/`` for any other results (a smoke run's figures stay beside it).
    Refuses (exit 2) a committed folder for the figures of any other results."""
    own = (
        Path(results).expanduser().resolve() == (ROOT / "experiments" / name / "results").resolve()
    )
    if docs is None:
        return ROOT / "docs" / name if own else Path(results) / "docs"
    folder = committed_folder(docs)
    if folder is not None and not own:
        refuse(
            f"--docs {shown(docs)}: the figures of {shown(results)} may not go into "
            f"{_relative(folder)}/ (committed results are made from experiments/{name}/"
            "results/ only); leave --docs out to write beside the results"
        )
    return Path(docs)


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
    jaxshear.use_cpu_cores()
    import jax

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
