"""``run(scene)``: the one entry point that scripts, the CLI and the experiments call:
checkpoints, reruns, resume and extension, split runs (:func:`merge`) and
:func:`add_samples`. What a run does and refuses: docs/long-runs.md.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
import threading
import time
from pathlib import Path

import xarray as xr

from jaxshear import memory
from jaxshear.checkpoint import CheckpointError, Store, output_lock
from jaxshear.hostloop import Ensemble
from jaxshear.io import to_dataset, write_netcdf
from jaxshear.memory import auto_batch
from jaxshear.options import Execution, Record
from jaxshear.scene import Scene, short_repr

LENGTH_FIELDS = ("steps", "t_over_N")


human_bytes = memory.human_bytes


class RunError(Exception):
    """A run that cannot start or resume as asked (the message says why)."""


def _progress_bar(total: int, enabled: bool | None, initial: int = 0):
    """A tqdm bar on stderr (steps per second and ETA); quiet unless stderr is a terminal."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="step",
        file=sys.stderr,
        dynamic_ncols=True,
        smoothing=0.1,
    )


@dataclasses.dataclass(frozen=True)
class Checkpointing:
    """When to checkpoint: every ``every_minutes`` minutes (checked after every chunk and
    batch, so at most that much work plus one chunk is lost to a kill), or every
    ``every_chunks`` chunks and every finished batch when that is given; always when a stop
    is asked (a signal, Ctrl-C, ``stop()``)."""

    every_chunks: int | None = None
    every_minutes: float | None = 5.0


def _scene_key(scene: Scene) -> dict:
    d = scene.to_dict()
    for f in LENGTH_FIELDS:
        d.pop(f, None)
    return d


def _part_samples(scene: Scene, samples) -> list[tuple[int, int]]:
    """Per size, the sample range [start, stop) this run covers."""
    if samples is None:
        return [(0, s) for s in scene.samples]
    start, stop = samples
    if not (isinstance(start, int) and isinstance(stop, int)) or start < 0 or stop <= start:
        raise RunError(
            f"samples must be a range START:STOP with 0 <= START < STOP, got {start}:{stop}"
        )
    return [(min(start, s), min(stop, s)) for s in scene.samples]


PENDING_BYTES = 64 * 2**20  # finished batches' states wait at most this long to be saved


def _waiting(model, others: int) -> int:
    """How many finished samples' states can wait on the devices to be saved (the runner
    saves and frees them before they exceed :data:`PENDING_BYTES`)."""
    return min(others, PENDING_BYTES // max(1, memory.state_bytes(model)) + 1)


HINT = "use smaller sizes, fewer samples, grid points or snapshots, or --memory-budget"


def _budgets(memory_budget, devices):
    """(host budget, device budget per device or None when the devices use the host's
    memory, runtime bytes to count, the budgets in words)."""
    dev_free = memory.device_available_bytes(devices)  # None on CPU
    if memory_budget is not None:
        b = float(memory_budget)
        words = f"the memory budget of {human_bytes(b)}"
        return b, None if dev_free is None else b, 0, words, words
    host_free = memory.available_bytes()
    host = memory.default_budget(host_free)
    pct = round(100 * memory.BUDGET_FRACTION)
    words = (
        "no memory budget"
        if host is None
        else f"the memory budget of {human_bytes(host)} ({pct}% of the "
        f"{human_bytes(host_free)} available)"
    )
    dev = dev_words = None
    if dev_free is not None:
        dev = memory.default_budget(dev_free)
        dev_words = (
            f"the device memory budget of {human_bytes(dev)} ({pct}% of the "
            f"{human_bytes(dev_free)} free on a device)"
        )
    return host, dev, memory.RUNTIME_BYTES, words, dev_words or words


def _accumulate(acc, model, count, points, kept, transient, snap_t, snap_q) -> dict:
    """The host memory of the sizes planned so far, with one more size."""
    return {
        "kept": acc["kept"] + kept,
        "transient": max(acc["transient"], transient),
        "samples": max(acc["samples"], count),
        "points": max(acc["points"], points),
        "snapshots": acc["snapshots"] + memory.snapshot_bytes(model, snap_t, snap_q),
        "sizes": acc["sizes"] + 1,
    }


def _host_estimate(acc, model, count, batch, points, chunk, snap_t, snap_q, n_obs):
    """(kept, transient, total) host bytes of this size, the total for the run so far
    with this size: every size's records and results stay until the Dataset is built."""
    kept, transient = memory.host_parts(
        model, count, batch, points, chunk=chunk, snapshot_times=snap_t, snapshot_samples=snap_q
    )
    new = _accumulate(acc, model, count, points, kept, transient, snap_t, snap_q)
    data = memory.dataset_bytes(
        new["sizes"], new["samples"], new["points"], n_obs, new["snapshots"]
    )
    return kept, transient, memory.HOST_SAFETY * (new["kept"] + new["transient"]) + data


def plan(
    scene, *, batch_size=None, chunk=256, samples=None, memory_budget=None, devices=None
) -> list[dict]:
    """Per size: samples, batch size and memory estimates (device per batch, host for the
    run so far), checked against the budget (default: 80% of the memory available, see
    jaxshear.memory) before anything is compiled. Raises RunError, one line naming the
    size, the estimate and the budget, for a size that does not fit."""
    import jax

    devices = tuple(devices if devices is not None else jax.devices())
    n_dev = len(devices)
    host_budget, dev_budget, runtime, words, dev_words = _budgets(memory_budget, devices)
    shared = dev_budget is None  # CPU: the devices' memory is the host's
    out = []
    kept_states = 0  # finished batches' states are freed once saved (see _Run): none kept
    acc = {"kept": 0, "transient": 0, "samples": 0, "points": 0, "snapshots": 0, "sizes": 0}
    for n, steps, (a, b) in zip(
        scene.sizes, scene.steps_per_size, _part_samples(scene, samples), strict=True
    ):
        if b <= a:
            continue
        model = scene.model(n)
        count = b - a
        points = memory.grid_points(steps, scene.grid.linear_until, scene.grid.points_per_decade)
        snap_t = len(scene.snapshots.steps_for(n))
        snap_q = sum(a <= i < b for i in scene.snapshots.samples) if snap_t else 0
        compiled = runtime and runtime + memory.COMPILE_BYTES * (len(out) + 1)

        batch = min(batch_size or auto_batch(model, count, n_dev, chunk), count)
        host = _host_estimate(
            acc, model, count, batch, points, chunk, snap_t, snap_q, model.record_width
        )[2]
        if host_budget is not None and host + compiled > host_budget:
            raise RunError(
                f"size {n} needs about {human_bytes(host + compiled)} of host memory "
                f"({count} samples x {points} grid points"
                + (f", {snap_t} snapshots of {snap_q} samples" if snap_q else "")
                + f"), more than {words}; {HINT}"
            )
        one = memory.device_bytes(model, 1, chunk, 1)
        if host_budget is not None:
            if shared:  # what the host part leaves, shared by the devices
                room = (host_budget - host - compiled - kept_states) / n_dev
            else:
                room = dev_budget - kept_states / n_dev
            fits = memory.largest_batch(model, room, chunk, 1)
            if fits < 1:
                need = f"size {n} needs about {human_bytes(one)} of"
                if not shared:
                    msg = f"{need} device memory per sample, more than {dev_words}"
                elif one > host_budget:
                    msg = f"{need} memory per sample, more than {words}"
                else:
                    msg = (
                        f"{need} memory per sample, more than the {human_bytes(max(room, 0))} "
                        f"left of {words} beside {human_bytes(host + compiled)} for the host"
                    )
                raise RunError(f"{msg}; {HINT}")
            if batch_size is None:  # with the finished states waiting to be saved
                while (
                    batch > 1
                    and memory.device_bytes(
                        model, batch, chunk, min(n_dev, batch), _waiting(model, count - batch)
                    )
                    > room
                ):
                    batch -= min(n_dev, batch)
        batch = max(1, -(-count // -(-count // batch)))  # the Ensemble evens its batches
        n_used = min(n_dev, batch)
        device = memory.device_bytes(
            model, batch, chunk, n_used, kept_samples=_waiting(model, count - batch)
        )
        kept, transient, host = _host_estimate(
            acc, model, count, batch, points, chunk, snap_t, snap_q, model.record_width
        )
        if host_budget is not None:
            need = host + compiled + (n_used * device + kept_states if shared else 0)
            if shared and need > host_budget:
                raise RunError(
                    f"size {n} needs about {human_bytes(need)} of memory (batches of {batch}, "
                    f"{human_bytes(host)} of it on the host), more than {words}; {HINT}"
                )
            if not shared and device + kept_states / n_dev > dev_budget:
                raise RunError(
                    f"size {n} needs about {human_bytes(device)} of device memory per device "
                    f"(batches of {batch}), more than {dev_words}; {HINT}"
                )
        acc = _accumulate(acc, model, count, points, kept, transient, snap_t, snap_q)
        out.append(
            {
                "size": n,
                "steps": steps,
                "first_sample": a,
                "samples": count,
                "batch": batch,
                "points": points,
                "bytes_per_sample": one,
                "bytes_per_batch": n_used * device,  # on all devices, kept states included
                "host_bytes": host,  # host memory of the run up to this size, Dataset included
            }
        )
    if not out:
        raise RunError(
            f"samples {samples[0]}:{samples[1]} holds no sample of any size "
            f"(sizes have {list(scene.samples)} samples)"
        )
    return out


def run(
    scene: Scene,
    *,
    write: bool = True,
    output=None,
    batch_size: int | None = None,
    chunk: int = 256,
    progress: bool | None = None,
    checkpoint: Checkpointing | bool | None = None,
    resume: bool = False,
    samples: tuple[int, int] | None = None,
    memory_budget: float | None = None,
    stop=None,
    log=None,
    keep_state: bool = False,
    force: bool = False,
) -> xr.Dataset:
    """Run a scene and return its observables as an xarray Dataset (see :mod:`jaxshear.io`).

    write: write the Dataset to netCDF (atomically) at ``output`` or ``scene.output_path``.
    batch_size, chunk: execution settings (they do not change any result).
    progress: show a progress bar on stderr (default: when stderr is a terminal).
    checkpoint: when to save the run's state beside the output (:class:`Checkpointing`;
        default ``Checkpointing()`` when writing: every few minutes, and on Ctrl-C), with a
        partial output each time; ``False``: never (a killed run starts over).
    resume: continue from the checkpoint beside the output (a longer scene extends it).
    samples: (start, stop), run only these samples of every size (a part, see merge).
    memory_budget: bytes a run may use; batches are sized to fit it.
    stop: a callable polled after every chunk; True checkpoints and stops the run (the
        returned Dataset is then partial: ``ds.attrs["partial"] == 1``).
    log: a callable for one-line messages (the CLI prints them on stderr).
    keep_state: keep the final state of a finished run beside its output (``OUT.ckpt/``),
        so that a longer scene can extend it later with ``resume=True``; by default a
        finished run leaves only its result.
    force: recompute, replacing an existing output and checkpoint.

    An output that already holds the finished result of the same scene is up to date: it
    is returned as it is (``ds.encoding["up_to_date"]`` is True) and nothing runs. An
    output or checkpoint of another scene is refused (:class:`RunError`) unless ``force``.
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a jaxshear.Scene, got {type(scene).__name__}")
    if checkpoint is None or checkpoint is True:
        checkpoint = Checkpointing() if write else False
    if (checkpoint or resume or keep_state) and not write:
        raise RunError(
            "checkpoints, keep_state and resume need write=True (they live beside the output)"
        )
    if keep_state and not checkpoint:
        raise RunError("keep_state needs checkpoints (the final state is a checkpoint)")
    if resume and force:
        raise RunError("resume and force exclude each other: resume continues, force starts afresh")
    out = Path(output if output is not None else scene.output_path)
    if write:
        check_output_path(output if output is not None else scene.output_path)
    sizes = plan(
        scene, batch_size=batch_size, chunk=chunk, samples=samples, memory_budget=memory_budget
    )
    if not write:
        _log_plan(log, sizes)
        return _Run(scene, sizes, chunk, None, None, progress, stop, None, samples).go()
    with output_lock(out):
        remove_stale_temporaries(out)
        store = Store(out)
        manifest = None
        if force:
            store.remove()
        else:
            current = _up_to_date(out, scene, samples, store, keep_state)
            if current is not None:
                if log is not None:
                    log(
                        f"{out} is up to date (the finished result of this scene): nothing to "
                        "run; --force recomputes it"
                    )
                return current
            if store.exists():
                manifest = _checkpoint_to_resume(store, out, scene, samples, resume)
            else:
                _refuse_existing_output(out, scene, samples, resume)
        _log_plan(log, sizes)
        return _Run(
            scene,
            sizes,
            chunk,
            store if checkpoint else None,
            manifest,
            progress,
            stop,
            out,
            samples,
            checkpoint or Checkpointing(),
            log,
            keep_state,
        ).go()


def _log_plan(log, sizes) -> None:
    if log is None:
        return
    for p in sizes:
        log(
            f"size {p['size']}: {p['samples']} samples in batches of {p['batch']}, about "
            f"{human_bytes(p['bytes_per_batch'])} of memory per batch"
        )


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
    from jaxshear.io import open_result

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
    from jaxshear.io import scene_of

    want = None if samples is None else f"{samples[0]}:{samples[1]}"
    return scene_of(ds) == scene and ds.attrs.get("sample_range") == want


def _up_to_date(out: Path, scene: Scene, samples, store: Store, keep_state: bool):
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


def _checkpoint_to_resume(store: Store, out: Path, scene: Scene, samples, resume: bool) -> dict:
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
        from jaxshear.io import scene_of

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


def _refuse_existing_output(out: Path, scene: Scene, samples, resume: bool) -> None:
    """With no checkpoint: refuse to overwrite the result of another scene (or of a
    shorter run of this one, which cannot be extended without its state)."""
    ds = _read_existing(out)
    if ds is None:
        if resume:
            raise RunError(f"no checkpoint to resume at {str(Store(out).folder)!r}")
        return
    from jaxshear.io import scene_of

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


class _Interrupt:
    """Ctrl-C in the Python API: the first SIGINT asks the run to checkpoint and stop at
    the next chunk boundary (then KeyboardInterrupt is raised); a second one stops at once.
    Installed only in the main thread over Python's default handler (the CLI has its own)."""

    def __init__(self, enabled: bool):
        self.enabled = (
            enabled
            and threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler
        )
        self.asked = False

    def __enter__(self):
        if self.enabled:
            signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True
        print("jaxshear: interrupted: checkpointing and stopping...", file=sys.stderr)

    def __exit__(self, *exc):
        if self.enabled:
            signal.signal(signal.SIGINT, signal.default_int_handler)


class _Run:
    def __init__(
        self,
        scene,
        sizes,
        chunk,
        store,
        manifest,
        progress,
        stop,
        out,
        samples,
        checkpointing=None,
        log=None,
        keep_state=False,
    ):
        self.scene, self.sizes, self.chunk = scene, sizes, chunk
        self.store, self.manifest, self.out = store, manifest, out
        self.progress, self.user_stop, self.samples = progress, stop, samples
        self.ckpt, self.log = checkpointing or Checkpointing(), log
        self.keep_state = keep_state
        self.results: dict[int, object] = {}
        self.stopped = False
        self.pending: dict[tuple[int, int], Ensemble] = {}  # finished batches not yet saved
        self.interrupt = _Interrupt(store is not None)

    def stop(self) -> bool:
        return self.interrupt.asked or (self.user_stop is not None and bool(self.user_stop()))

    def _ensemble(self, p) -> Ensemble:
        s = self.scene
        batch = p["batch"]
        if self.manifest is not None:
            batch = self.manifest["batch_sizes"].get(str(p["size"]), batch)
        first, count = p["first_sample"], p["samples"]
        record = Record(
            linear_until=s.grid.linear_until,
            points_per_decade=s.grid.points_per_decade,
            snapshot_steps=s.snapshots.steps_for(p["size"]),
            snapshot_samples=[i for i in s.snapshots.samples if first <= i < first + count],
        )
        return Ensemble(
            s.model(p["size"]),
            samples=count,
            steps=p["steps"],
            seed=s.seed,
            record=record,
            execution=Execution(batch_size=batch, chunk=self.chunk),
            first_sample=first,
            keep_states=self.store is not None,  # until saved (then freed), for checkpoints
        )

    def go(self) -> xr.Dataset:
        with self.interrupt:
            ds = self._go()
        if self.interrupt.asked:
            raise KeyboardInterrupt(
                f"interrupted: checkpointed; partial results in {self.out}; resume=True continues"
            )
        return ds

    def _go(self) -> xr.Dataset:
        ensembles = [self._ensemble(p) for p in self.sizes]
        if self.store is not None and self.manifest is None:
            self.manifest = self.store.new_manifest(
                self.scene.to_toml(),
                self.samples,
                {p["size"]: e.batch for p, e in zip(self.sizes, ensembles, strict=True)},
            )
        done = 0
        if self.manifest is not None and self.manifest["batches"]:  # restore the checkpoint
            for p, ens in zip(self.sizes, ensembles, strict=True):
                for i in range(len(ens.ranges)):
                    if f"{p['size']}/{i}" in self.manifest["batches"]:
                        try:
                            ens.import_batch(i, self.store.load_batch(self.manifest, p["size"], i))
                        except (CheckpointError, ValueError) as e:
                            raise RunError(str(e)) from None
                        done += ens.runs[i].t
                if ens.runs:  # partial outputs keep showing every size restored
                    self.results[p["size"]] = ens.result(partial=True)
        total = sum(len(e.ranges) * p["steps"] for p, e in zip(self.sizes, ensembles, strict=True))
        bar = _progress_bar(total, self.progress, initial=done)
        self._last_save, self._chunks = time.monotonic(), 0
        try:
            for p, ens in zip(self.sizes, ensembles, strict=True):
                if bar is not None:
                    bar.set_description(f"N={p['size']}")
                finished = ens.run(
                    progress=None if bar is None else bar.update,
                    after_chunk=lambda i, p=p, ens=ens: self._after_chunk(p, ens, i),
                    after_batch=lambda i, p=p, ens=ens: self._after_batch(p, ens, i),
                    stop=self.stop,
                )
                if not finished:
                    self.stopped = True
                    if self.store is not None:
                        self._save(p, ens, running=max(ens.runs))
                    self.results[p["size"]] = ens.result(partial=True)
                    return self._write(partial=True, reached=ens)
                self.results[p["size"]] = ens.result()
        finally:
            if bar is not None:
                bar.close()
        if self.store is not None and self.keep_state:
            self._save_pending()
            self.manifest["finished"] = True
            self.store.save_manifest(self.manifest)
        ds = self._write(partial=False)
        if self.store is not None and not self.keep_state:
            self.store.remove()  # a finished run leaves only its result
        return ds

    def _due(self) -> bool:
        due = self.ckpt.every_chunks is not None and self._chunks >= self.ckpt.every_chunks
        minutes = self.ckpt.every_minutes
        return due or (minutes is not None and time.monotonic() - self._last_save >= 60 * minutes)

    def _after_chunk(self, p, ens, i) -> None:
        if self.store is None:
            return
        self._chunks += 1
        if self._due():
            self._save(p, ens, running=i)

    def _after_batch(self, p, ens, i) -> None:
        """A finished batch is saved with the next checkpoint (at once if one is due, or
        when checkpoints are counted in chunks)."""
        if self.store is None:
            return
        self.pending[(p["size"], i)] = ens
        waiting = sum(memory.state_bytes(e.model) * e.batch for e in self.pending.values())
        if self.ckpt.every_chunks is not None or self._due() or waiting > PENDING_BYTES:
            self._save(p, ens)

    def _save_pending(self) -> None:
        """Save the finished batches not saved yet, then free their states (their records
        and snapshots are all the result needs)."""
        for (n, i), ens in sorted(self.pending.items()):
            self.store.save_batch(self.manifest, n, i, ens.export_batch(i), True)
            ens.runs[i].state = None
        self.pending.clear()

    def _save(self, p, ens, running: int | None = None) -> None:
        """Checkpoint: the finished batches not saved yet and the running batch (if any),
        then the partial output."""
        self._save_pending()
        if running is not None and not ens.runs[running].finished:
            self.store.save_batch(
                self.manifest, p["size"], running, ens.export_batch(running), False
            )
        self._last_save, self._chunks = time.monotonic(), 0
        self.results[p["size"]] = ens.result(partial=True)
        self._write(partial=True, reached=ens)

    def _write(self, partial: bool, reached=None) -> xr.Dataset:
        results = {n: self.results[n] for n in self.scene.sizes if n in self.results}
        extra = {"partial": int(partial)}
        if partial and reached is not None:
            extra["step_reached"] = int(min(r.t for r in reached.runs.values()))
            extra["size_reached"] = int(reached.model.lattice.length)
        if self.samples is not None:
            extra["sample_range"] = f"{self.samples[0]}:{self.samples[1]}"
        ds = to_dataset(self.scene, results, extra_attrs=extra)
        if self.out is not None:  # None: the caller asked for no file
            write_netcdf(ds, self.out)
        return ds


def merge(paths, output=None) -> xr.Dataset:
    """Join the part files of a scene run with ``samples=(start, stop)`` into one Dataset,
    identical (data and coordinates) to a single run of all samples."""
    from jaxshear.io import from_dataset, open_result, scene_of

    if not paths:
        raise RunError("merge needs at least one part file")
    parts = [open_result(p) for p in paths]
    scene = scene_of(parts[0])
    for path, ds in zip(paths, parts, strict=True):
        if scene_of(ds) != scene:
            raise RunError(f"{path} was made by another scene than {paths[0]}")
        if ds.attrs.get("partial"):
            raise RunError(f"{path} is a partial result (step {ds.attrs.get('step_reached')})")
    results = {}
    for n, total in zip(scene.sizes, scene.samples, strict=True):
        pieces = sorted(
            (r for ds in parts if (r := from_dataset(ds, scene, n)) is not None),
            key=lambda r: r.samples[0],
        )
        ids = [int(i) for r in pieces for i in r.samples]
        if ids != list(range(total)):
            raise RunError(
                f"the parts hold samples {ids[:3]}... of size {n}, not each of "
                f"0..{total - 1} exactly once"
            )
        results[n] = pieces[0].concatenate(pieces[1:])
    ds = to_dataset(scene, results, extra_attrs={"partial": 0, "merged_from": len(paths)})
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
    from jaxshear.io import from_dataset, open_result, scene_of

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
