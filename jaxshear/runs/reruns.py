"""What already exists at an output before a run: the output path check, an up-to-date
result, a checkpoint to resume, an output that must not be overwritten, and stale
temporaries. The contract: docs/long-runs.md.
"""

from __future__ import annotations

import os
from pathlib import Path

from jaxshear.core.checks import short_repr
from jaxshear.files.checkpoint import CheckpointError, Store
from jaxshear.files.scene import Scene
from jaxshear.runs.planning import RunError

LENGTH_FIELDS = ("steps", "t_over_N")


def _scene_key(scene: Scene) -> dict:
    d = scene.to_dict()
    for f in LENGTH_FIELDS:
        d.pop(f, None)
    return d


NAME_MAX = 255  # bytes of a file name on common file systems
NAME_SLACK = 32  # what checkpoint, lock and temporary names add to the output's name


def check_output_path(path) -> None:
    """Refuse, before any work, an output path that cannot be written: a folder (or a
    path ending in a separator), an over-long file name, a parent that is a file or is not
    writable."""
    text, out = os.fspath(path), Path(path)
    if text.endswith(("/", os.sep)) or out.is_dir() or out.name in ("", ".", ".."):
        raise RunError(
            f"output {short_repr(text)} is a folder: give a file path such as "
            f"{short_repr(str(out / 'result.nc'))}"
        )
    length = len(os.fsencode(out.name))
    if length > NAME_MAX - NAME_SLACK:
        raise RunError(
            f"output file name must be at most {NAME_MAX - NAME_SLACK} bytes (checkpoint and "
            f"temporary names add {NAME_SLACK}), got {length} bytes: {short_repr(out.name)}"
        )
    folder = out.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise RunError(f"output folder {short_repr(str(folder))} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise RunError(f"output folder {short_repr(str(folder))} is not writable")
    if out.exists() and not os.access(out, os.W_OK):
        raise RunError(f"output {short_repr(text)} exists and is not writable")


def _read_existing(out: Path):
    """The Dataset at ``out`` (None if there is none); RunError if it is not a result."""
    from jaxshear.files.netcdf import open_result

    if not out.exists():
        return None
    try:
        return open_result(out)
    except (OSError, ValueError) as e:
        raise RunError(
            f"{out} exists and is not a readable jaxshear result ({short_repr(str(e), 120)}): "
            "write elsewhere with -o, or --force to replace it"
        ) from None


def _same_run(ds, scene: Scene, samples) -> bool:
    from jaxshear.files.io import scene_of

    want = None if samples is None else f"{samples[0]}:{samples[1]}"
    return scene_of(ds) == scene and ds.attrs.get("sample_range") == want


def up_to_date(out: Path, scene: Scene, samples, store: Store, keep_state: bool):
    """The finished result of this very scene (and sample range) at ``out``, or None."""
    ds = _read_existing(out)
    if ds is None or ds.attrs.get("partial") or not _same_run(ds, scene, samples):
        return None
    if store.exists():
        try:
            manifest = store.load_manifest()
        except CheckpointError:
            manifest = None
        stale = (  # the state of this run, killed after it wrote its final result
            manifest is not None
            and not manifest.get("finished")
            and not keep_state
            and Scene.from_toml_string(manifest["scene"]) == scene
            and manifest.get("samples") == (None if samples is None else list(samples))
        )
        if stale:
            store.remove()  # (another scene's checkpoint is left alone)
    ds.encoding["up_to_date"] = True
    return ds


def _differences(a: Scene, b: Scene) -> list[str]:
    da, db = a.to_dict(), b.to_dict()
    return sorted(k for k in set(da) | set(db) if da.get(k) != db.get(k))


def checkpoint_to_resume(store: Store, out: Path, scene: Scene, samples, resume: bool) -> dict:
    """The verified manifest of the checkpoint beside ``out`` that this run continues;
    RunError (changing nothing on disk) if it cannot or may not be continued."""
    try:
        manifest = store.load_manifest()
    except CheckpointError as e:
        raise RunError(f"{e}: --force discards it and starts afresh") from None
    old = Scene.from_toml_string(manifest["scene"])
    if not resume:
        if _scene_key(old) == _scene_key(scene):
            what = (
                "the final state of a finished run" if manifest.get("finished") else "a checkpoint"
            )
            raise RunError(
                f"{what} of this scene is kept at {str(store.folder)!r}: continue or extend "
                "it with --resume, or --force to start afresh"
            )
        raise RunError(
            f"a checkpoint of another scene (it differs in {', '.join(_differences(old, scene))}) "
            f"exists at {str(store.folder)!r}: resume it with its own scene, write elsewhere "
            "with -o, or --force to replace it"
        )
    manifest = _validated_manifest(store, scene, samples)
    existing = _read_existing(out)
    if existing is not None and not existing.attrs.get("partial"):
        from jaxshear.files.io import scene_of

        made = scene_of(existing)
        want = manifest.get("samples")
        want = None if want is None else f"{want[0]}:{want[1]}"
        if made != old or existing.attrs.get("sample_range") != want:
            diff = ", ".join(_differences(old, made)) or "sample_range"
            raise RunError(
                f"{out} was replaced after its checkpoint was made (its scene differs from the "
                f"checkpoint's in {diff}, e.g. grown by add_samples): resuming would overwrite "
                "it with the checkpoint's run; --force recomputes, -o writes elsewhere"
            )
    try:  # every file the manifest names, before anything is deleted
        store.verify(manifest)
    except CheckpointError as e:
        raise RunError(str(e)) from None
    store.remove_unreferenced(manifest)
    return manifest


def refuse_existing_output(out: Path, scene: Scene, samples, resume: bool) -> None:
    """With no checkpoint: refuse to overwrite the result of another scene (or of a
    shorter run of this one, which cannot be extended without its state)."""
    ds = _read_existing(out)
    if ds is None:
        if resume:
            raise RunError(f"no checkpoint to resume at {str(Store(out).folder)!r}")
        return
    from jaxshear.files.io import scene_of

    made = scene_of(ds)
    if ds.attrs.get("partial") and _same_run(ds, scene, samples) and not resume:
        return  # a partial result of this scene whose state is gone: run it again
    if _scene_key(made) == _scene_key(scene) and not ds.attrs.get("partial"):
        raise RunError(
            f"{out} holds a finished run of this scene with {list(made.steps_per_size)} steps, "
            "and its final state was not kept, so it cannot be extended: --force recomputes "
            "it (add --keep-state to allow extending it later)"
        )
    if resume:
        raise RunError(f"no checkpoint to resume at {str(Store(out).folder)!r}")
    diff = ", ".join(_differences(made, scene)) or "sample_range"
    raise RunError(
        f"{out} holds the result of another scene (it differs in {diff}): write elsewhere "
        "with -o, or --force to replace it"
    )


def remove_stale_temporaries(out: Path) -> None:
    """Delete the temporary files a killed run left beside ``out`` and in its checkpoint
    folder (called with the output lock held, so no live run owns them)."""
    for folder, pattern in (
        (out.parent, f".{out.name}.*.tmp"),
        (out.with_name(out.name + ".ckpt"), ".*.tmp"),
    ):
        if folder.is_dir():
            for p in folder.glob(pattern):
                p.unlink(missing_ok=True)


def _validated_manifest(store: Store, scene: Scene, samples) -> dict:
    try:
        manifest = store.load_manifest()
    except CheckpointError as e:
        raise RunError(str(e)) from None
    old = Scene.from_toml_string(manifest["scene"])
    if _scene_key(old) != _scene_key(scene):
        diff = sorted(
            k
            for k in set(_scene_key(old)) | set(_scene_key(scene))
            if _scene_key(old).get(k) != _scene_key(scene).get(k)
        )
        raise RunError(
            f"the checkpoint at {str(store.folder)!r} was made by a scene that "
            f"differs in {', '.join(diff)}; only the length (steps or t_over_N) "
            "may change on resume"
        )
    for n in scene.sizes:
        if n in old.sizes and old.model(n).waiting_times != scene.model(n).waiting_times:
            raise RunError(
                f"the checkpoint at {str(store.folder)!r} has the waiting times "
                f"{list(old.model(n).waiting_times)} at size {n}, this scene "
                f"{list(scene.model(n).waiting_times)} (the default ones follow the run's "
                "length): give [aging] t_over_N or steps to extend a run with two-time "
                "observables"
            )
    old_samples = manifest.get("samples")
    new_samples = None if samples is None else list(samples)
    if old_samples != new_samples:
        raise RunError(
            f"the checkpoint covers samples {old_samples}, this run asks for {new_samples}"
        )
    for n, steps in zip(scene.sizes, scene.steps_per_size, strict=True):
        for key, entry in manifest["batches"].items():
            if key.startswith(f"{n}/") and entry["t"] > steps:
                raise RunError(
                    f"the checkpoint has run size {n} to step {entry['t']}, beyond "
                    f"this scene's {steps} steps"
                )
    return manifest
