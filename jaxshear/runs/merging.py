"""Merging results: several result files of one scene (parts of its sizes and samples,
written on one machine or many) into one, bit for bit the result of a single run, and more
samples added to a finished size (docs/long-runs.md)."""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from jaxshear.files.io import to_dataset
from jaxshear.files.netcdf import write_netcdf
from jaxshear.files.provenance import MACHINE_ATTRS
from jaxshear.files.scene import Scene
from jaxshear.runs.planning import RunError
from jaxshear.runs.runner import PART_FIELDS, run


def _physics(scene: Scene) -> dict:
    d = scene.to_dict()
    for f in PART_FIELDS:
        d.pop(f, None)
    return d


def _per_size(scene: Scene) -> dict:
    """{size: (samples, steps)} of a scene."""
    return {
        n: (c, s) for n, c, s in zip(scene.sizes, scene.samples, scene.steps_per_size, strict=True)
    }


def _differs(a: dict, b: dict) -> str:
    return ", ".join(sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k)))


def _merged_scene(paths, scenes, target: Scene | None) -> Scene:
    """The scene of the merged result: ``target``, or the parts' common scene, or (parts
    split by size: scenes that differ in their sizes only) the scene of all their sizes,
    in increasing order. RunError naming the part and the difference otherwise."""
    ref_path, ref = (paths[0], scenes[0]) if target is None else ("the scene", target)
    sizes = {} if target is None else _per_size(target)
    for path, s in zip(paths, scenes, strict=True):
        if _physics(s) != _physics(ref):
            raise RunError(
                f"{path} was made by another scene than {ref_path} (it differs in "
                f"{_differs(_physics(s), _physics(ref))})"
            )
        for n, (count, steps) in _per_size(s).items():
            if target is not None and n not in sizes:
                raise RunError(f"{path} holds size {n}, which the scene has not ({list(sizes)})")
            if n in sizes and sizes[n] != (count, steps):
                raise RunError(
                    f"{path} runs size {n} with {count} samples to step {steps}, "
                    f"{ref_path if target is not None else 'another part'} with "
                    f"{sizes[n][0]} samples to step {sizes[n][1]}"
                )
            sizes[n] = (count, steps)
    if target is not None:
        return target
    if all(s == scenes[0] for s in scenes):
        return scenes[0]
    order = sorted(sizes)
    by_t_over_n = all(s.steps is None for s in scenes) and len({s.t_over_N for s in scenes}) == 1
    return ref.replace(
        sizes=tuple(order),
        samples=tuple(sizes[n][0] for n in order),
        steps=None if by_t_over_n else tuple(sizes[n][1] for n in order),
        t_over_N=ref.t_over_N if by_t_over_n else None,
    )


def merge(paths, output=None, scene: Scene | None = None, attrs: dict | None = None):
    """Join part files into one Dataset, identical (data and coordinates) to a single run
    of all their samples and sizes.

    Parts are runs of a scene with ``samples=(start, stop)``, or runs of scenes that differ
    from each other in their sizes only (a scene split by size, each part a scene of its own
    sizes, itself split by samples or not), in any mix. The merged scene is ``scene`` when
    given, else the parts' common scene, else the one with all the parts' sizes in
    increasing order. Every sample of every size must be held exactly once. The attributes
    are rebuilt (provenance of this merge, ``merged_from``; ``attrs`` adds more); the
    files are read and joined by jaxshear itself, not by xarray's combine functions."""
    from jaxshear.files.io import from_dataset, scene_of
    from jaxshear.files.netcdf import open_result

    paths = [str(p) for p in paths]
    if not paths:
        raise RunError("merge needs at least one part file")
    if scene is not None and not isinstance(scene, Scene):
        raise TypeError(f"scene must be a jaxshear.Scene, got {type(scene).__name__}")
    parts = [open_result(p) for p in paths]
    scenes = [scene_of(ds) for ds in parts]
    for path, ds in zip(paths, parts, strict=True):
        if ds.attrs.get("partial"):
            raise RunError(f"{path} is a partial result (step {ds.attrs.get('step_reached')})")
    target = _merged_scene(paths, scenes, scene)
    results = {}
    for n, total in zip(target.sizes, target.samples, strict=True):
        pieces = sorted(
            (
                r
                for ds, s in zip(parts, scenes, strict=True)
                if n in s.sizes and (r := from_dataset(ds, s, n)) is not None
            ),
            key=lambda r: r.samples[0],
        )
        ids = [int(i) for r in pieces for i in r.samples]
        if ids != list(range(total)):
            held = f"samples {ids[:3]}..." if ids else "no sample"
            raise RunError(
                f"the parts hold {held} of size {n}, not each of 0..{total - 1} exactly once"
            )
        results[n] = pieces[0].concatenate(pieces[1:])
    # where the parts were made (their bits may depend on it: docs/randomness.md)
    made = {
        key: ", ".join(dict.fromkeys(str(ds.attrs.get(key, "unknown")) for ds in parts))
        for key in MACHINE_ATTRS
    }
    extra = {"partial": 0, "merged_from": len(paths), **made, **(attrs or {})}
    ds = to_dataset(target, results, extra_attrs=extra)
    if output is not None:
        write_netcdf(ds, output)
    return ds


def add_samples(path, size: int, total: int, *, part=None, log=None, **run_kw) -> xr.Dataset:
    """Give one size of a finished result file more samples, in place.

    Runs samples [n, total) of that size alone (n: the samples it has) as a part file
    beside it (``part``, default ``STEM.N{size}.{n}-{total}.nc``; checkpointed and
    resumable like any run, keyword arguments as for :func:`run`), then rewrites ``path``
    (atomically) as the result of the scene with ``total`` samples for that size. Since
    sample i depends on (seed, i) only, that file is identical to a single run of the new
    scene. Scenes with snapshots are refused (their samples are fixed by the scene)."""
    from jaxshear.files.io import from_dataset, scene_of
    from jaxshear.files.netcdf import open_result

    path = Path(path)
    ds = open_result(path)
    scene = scene_of(ds)
    if ds.attrs.get("partial"):
        raise RunError(f"{path} is a partial result: finish it first (--resume)")
    if "sample_range" in ds.attrs:
        raise RunError(f"{path} is a part of a split run: merge the parts first")
    if size not in scene.sizes:
        raise RunError(f"size must be one of the scene's sizes {list(scene.sizes)}, got {size}")
    if scene.snapshots.steps or scene.snapshots.t_over_N:
        raise RunError("add_samples does not extend scenes with snapshots")
    i = scene.sizes.index(size)
    have = scene.samples[i]
    if total <= have:
        raise RunError(f"total must be > the {have} samples of size {size}, got {total}")
    counts = list(scene.samples)
    counts[i] = total
    new_scene = scene.replace(samples=tuple(counts))
    part_scene = new_scene.replace(
        sizes=(size,),
        samples=(total,),
        steps=None if scene.steps is None else (scene.steps[i],),
    )
    part = (
        Path(part) if part is not None else path.with_name(f"{path.stem}.N{size}.{have}-{total}.nc")
    )
    done = None
    if part.exists():
        p = open_result(part)
        if not p.attrs.get("partial") and scene_of(p) == part_scene:
            done = p
    if done is None:
        resume = part.with_name(part.name + ".ckpt").joinpath("manifest.json").exists()
        done = run(part_scene, output=part, samples=(have, total), resume=resume, log=log, **run_kw)
        if done.attrs.get("partial"):
            return done  # stopped early: run again to resume
    results = {n: from_dataset(ds, scene, n) for n in scene.sizes}
    results[size] = results[size].concatenate([from_dataset(done, part_scene, size)])
    out = to_dataset(new_scene, results, extra_attrs={"partial": 0})
    write_netcdf(out, path)
    return out
