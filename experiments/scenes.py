"""Run a folder's scene files, resumably, and keep smoke runs away from committed results
(shared by the experiment scripts).

A finished scene is not run again; a stopped or killed one resumes from its checkpoint;
each run's wall time is appended to ``timings.json`` in the output folder. Smoke and quick
runs write under ``out/smoke/`` (git-ignored) unless given another folder, and never into
a folder of committed results (:data:`COMMITTED`).
"""

from __future__ import annotations

import itertools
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
    ROOT / "experiments" / "jumps" / "results",
    ROOT / "experiments" / "ages" / "results",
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


# --- long scenes in parts --------------------------------------------------------------
# A study too long for one stretch of machine time is split into parts, each a (scene,
# size, sample range) that finishes within one; a part runs as its own resumable run into
# ``OUT/parts/``, a finished part is committed, and a scene whose parts are all there is
# merged into ``OUT/NAME.nc`` (the parts are then removed: the merged file holds them
# bit for bit, a test checks it), so a session that stops leaves finished parts, never
# a half-merged scene.


def part_path(out: Path, name: str, size: int, samples: tuple[int, int]) -> Path:
    """The output file of one part: ``OUT/parts/NAME-N{size}-s{start}-{stop}.nc``."""
    return out / "parts" / f"{name}-N{size}-s{samples[0]}-{samples[1]}.nc"


def split_samples(total: int, parts: int) -> list[tuple[int, int]]:
    """``0..total`` in ``parts`` contiguous ranges as even as possible."""
    edges = [round(i * total / parts) for i in range(parts + 1)]
    return [(a, b) for a, b in itertools.pairwise(edges) if b > a]


def scene_parts(scene: jaxshear.Scene, splits: dict | None = None):
    """The parts of ``scene``: one per size, size N split into ``splits[N]`` sample
    ranges (default 1). Yields (size, (start, stop), the one-size scene to run)."""
    splits = splits or {}
    for n, total in zip(scene.sizes, scene.samples, strict=True):
        one = scene.replace(sizes=(n,), samples=(total,))
        for rng in split_samples(total, splits.get(n, 1)):
            yield n, rng, one


def run_parts(
    folder: Path, jobs, out: Path, smoke=None, checkpoint_minutes=5.0, log=print, merge=True
) -> int:
    """Run the parts ``jobs``, a list of (scene name, size, splits of that size), in
    that order, then merge every scene whose parts are all finished. A finished part is
    not run again, a stopped one resumes from its checkpoint; each part's wall time goes
    to ``OUT/timings.json`` with the CPU it ran on (``merge=False``: leave the parts as
    they are). Returns 2 if any part could not run."""
    import jax

    from jaxshear.core.machine import fingerprint

    (out / "parts").mkdir(parents=True, exist_ok=True)
    timings = out / "timings.json"
    record = json.loads(timings.read_text()) if timings.exists() else []
    status = 0
    scenes = {}
    for name, size, splits in jobs:
        if name not in scenes:
            scene = jaxshear.Scene.from_toml(folder / f"{name}.toml")
            scenes[name] = smoke(scene) if smoke is not None else scene
        scene = scenes[name]
        if finished(out / f"{name}.nc", scene):
            continue
        for n, rng, one in scene_parts(scene, {size: splits}):
            if n != size:
                continue
            path = part_path(out, name, n, rng)
            label = f"{name} N={n} samples {rng[0]}:{rng[1]}"
            if _part_finished(path, one, rng):
                log(f"{label}: done already")
                continue
            ckpt = path.with_name(path.name + ".ckpt")
            resume = ckpt.joinpath("manifest.json").exists()
            log(f"{label}: {'resuming' if resume else 'starting'} -> {path}")
            t0 = time.perf_counter()
            try:
                run(
                    one,
                    output=path,
                    samples=rng,
                    resume=resume,
                    checkpoint=Checkpointing(every_minutes=checkpoint_minutes),
                    log=lambda m: log(f"  {m}"),
                )
            except (RunError, CheckpointError) as e:
                advice = f"; delete {ckpt} to run this part afresh" if resume else ""
                print(f"error: {label}: not run: {e}{advice}", file=sys.stderr, flush=True)
                status = 2
                continue
            wall = time.perf_counter() - t0
            record.append(
                {
                    "scene": name,
                    "size": n,
                    "samples": list(rng),
                    "smoke": smoke is not None,
                    "resumed": resume,
                    "wall_s": round(wall, 1),
                    "devices": jax.device_count(),
                    "cpu": fingerprint(),
                }
            )
            timings.write_text(json.dumps(record, indent=1))
            log(f"{label}: {wall:.0f} s")
    for scene in scenes.values() if merge else ():
        merge_parts(scene, out, log)
    return status


def _part_finished(path: Path, scene: jaxshear.Scene, samples: tuple[int, int]) -> bool:
    if not finished(path, scene):
        return False
    ds = jaxshear.open_result(path)
    return ds.attrs.get("sample_range") == f"{samples[0]}:{samples[1]}"


def merge_parts(scene: jaxshear.Scene, out: Path, log=print) -> bool:
    """Merge the finished parts of ``scene`` in ``OUT/parts/`` into ``OUT/NAME.nc`` when
    every part is there, then remove the parts; True if the scene's file is complete."""
    from jaxshear.runs.merging import merge

    target = out / f"{scene.name}.nc"
    if finished(target, scene):
        return True
    held = {}
    for n, total in zip(scene.sizes, scene.samples, strict=True):
        for path in sorted((out / "parts").glob(f"{scene.name}-N{n}-s*-*.nc")):
            a, b = (int(x) for x in path.stem.rsplit("-s", 1)[1].split("-"))
            one = scene.replace(sizes=(n,), samples=(total,))
            if _part_finished(path, one, (a, b)):
                held[path] = (n, a, b)
    for n, total in zip(scene.sizes, scene.samples, strict=True):
        ranges = sorted((a, b) for m, a, b in held.values() if m == n)
        ids = [i for a, b in ranges for i in range(a, b)]
        if ids != list(range(total)):
            return False
    merge(sorted(held), target, scene=scene)
    for path in held:
        path.unlink()
    log(f"{scene.name}: merged {len(held)} parts -> {target}")
    return True


def parts_main(
    folder: Path, study: str, jobs, smoke, doc: str, argv=None, whole=(), whole_smoke=None
) -> int:
    """The command line of a study run in parts: ``--only`` scenes, ``--sizes`` (of the
    parts), ``--smoke`` (``smoke``: (scene) -> the scene at tiny sizes, with a dict from
    each size to its tiny one, ``smoke.sizes``), ``--out`` and ``--checkpoint-minutes``.
    ``whole``: scenes of the study run whole (:func:`run_scenes`, ``whole_smoke`` their
    smoke), before the parts."""
    import argparse

    names = [*whole, *sorted({j[0] for j in jobs})]
    sizes = sorted({j[1] for j in jobs})
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=names, default=names)
    p.add_argument(
        "--sizes",
        nargs="+",
        type=int,
        choices=sizes,
        default=sizes,
        help="the parts of these sizes only",
    )
    p.add_argument("--smoke", action="store_true", help="tiny sizes, into scratch")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: results/)")
    p.add_argument("--checkpoint-minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    jaxshear.use_cpu_cores()
    out = scratch_output(args.out, study) if args.smoke else (args.out or folder / "results")
    status = 0
    if any(n in whole for n in args.only):
        status = run_scenes(
            folder,
            [n for n in args.only if n in whole],
            out,
            whole_smoke if args.smoke else None,
            args.checkpoint_minutes,
        )
    chosen = [j for j in jobs if j[0] in args.only and j[1] in args.sizes]
    if args.smoke:
        chosen = [(name, smoke.sizes[n], splits) for name, n, splits in chosen]
    if chosen:
        status = max(
            status,
            run_parts(folder, chosen, out, smoke if args.smoke else None, args.checkpoint_minutes),
        )
    return status


# --- the pages of the studies ------------------------------------------------------------


def timings_line(results: Path, prefixes: tuple[str, ...] = ("",)) -> str:
    """One sentence on the wall time of the finished (not smoke) parts of the scenes whose
    names start with one of ``prefixes``, from ``RESULTS/timings.json``, and the CPUs
    they ran on ("" when there is no such part), with the note of any part that has one
    (a wall time that includes time stopped, say)."""
    path = Path(results) / "timings.json"
    if not path.exists():
        return ""
    log = [
        e
        for e in json.loads(path.read_text())
        if not e["smoke"] and str(e["scene"]).startswith(prefixes) and "cpu" in e
    ]
    if not log:
        return ""
    cpus = sorted({f"{e['cpu']['cpu_model']} ({e['cpu']['xla_cpu_isa']})" for e in log})
    minutes = sum(e["wall_s"] for e in log) / 60
    notes = "".join(
        f" Part {e['scene']} N = {e['size']} samples {e['samples'][0]}-{e['samples'][1] - 1}: "
        f"{e['note']}."
        for e in log
        if e.get("note")
    )
    return (
        f"Runs: {len(log)} parts, {minutes:.1f} minutes of wall time (results/timings.json), "
        f"on {', '.join(cpus)}.{notes}"
    )


def write_page(docs: Path, name: str, lines) -> Path:
    """Write a study's machine-written page ``DOCS/NAME`` and return its path."""
    docs = Path(docs)
    docs.mkdir(parents=True, exist_ok=True)
    path = docs / name
    path.write_text("\n".join(lines) + "\n")
    return path


def page_main(doc: str, results: Path, docs: Path, make, argv=None) -> int:
    """The command line of a study's analysis: ``--results`` and ``--docs`` (defaults
    ``results`` and ``docs``); ``make(results, docs)`` writes the page and returns its
    path, which is then printed."""
    import argparse

    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--results", type=Path, default=results)
    p.add_argument("--docs", type=Path, default=docs)
    args = p.parse_args(argv)
    path = make(args.results, args.docs)
    print(Path(path).read_text())
    return 0
