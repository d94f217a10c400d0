"""``run(scene)``: the one entry point that scripts, the CLI and the experiments call:
checkpoints, reruns, resume and extension, split runs (:func:`merge`) and
:func:`add_samples`. The memory plan is in :mod:`jaxshear.runs.planning`, the decisions about
an existing output in :mod:`jaxshear.runs.reruns`. What a run does and refuses: docs/long-runs.md.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from pathlib import Path

import xarray as xr

from jaxshear.ensemble import memory
from jaxshear.ensemble.hostloop import Ensemble
from jaxshear.ensemble.options import Checkpointing, Execution, Record
from jaxshear.files.checkpoint import CheckpointError, Store, output_lock
from jaxshear.files.io import to_dataset
from jaxshear.files.netcdf import write_netcdf
from jaxshear.files.scene import Scene
from jaxshear.runs.planning import PENDING_BYTES, RunError, autotuned, log_plan, plan
from jaxshear.runs.planning import human_bytes as human_bytes
from jaxshear.runs.reruns import (
    check_output_path,
    checkpoint_to_resume,
    refuse_existing_output,
    remove_stale_temporaries,
    up_to_date,
)


class _Report:
    """Progress handed to a callable: ``report(done, total)`` after every chunk, in steps
    of batches (the bar's units), ``done`` counting from the start of the run."""

    def __init__(self, report, total: int, initial: int):
        self.report, self.total, self.done = report, total, initial
        report(initial, total)

    def update(self, n: int) -> None:
        self.done += n
        self.report(self.done, self.total)

    def set_description(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(total: int, enabled, initial: int = 0):
    """A tqdm bar on stderr (steps per second and ETA); quiet unless stderr is a terminal.
    ``enabled`` may be a callable instead, given (done, total) after every chunk."""
    if callable(enabled):
        return _Report(enabled, total, initial)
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


def run(
    scene: Scene,
    *,
    output=None,
    execution: Execution | None = None,
    checkpoint: Checkpointing | bool | None = None,
    write: bool = True,
    resume: bool = False,
    samples: tuple[int, int] | None = None,
    stop=None,
    log=None,
    keep_state: bool = False,
    force: bool = False,
) -> xr.Dataset:
    """Run a scene in this process and return its observables as an xarray Dataset (see
    :mod:`jaxshear.files.io`); ``jaxshear.run`` (:func:`jaxshear.dask.cluster.run`) is this
    without ``client``.

    output: where to write (default ``scene.output_path``).
    execution: how it executes (:class:`jaxshear.Execution`: batch_size, chunk,
        memory_budget, progress; none of it changes a result): memory_budget is the bytes
        a run may use (batches are sized to fit it); progress None shows a bar on stderr
        when it is a terminal, True or False a bar or none, a callable is given (steps
        done, steps in all) after every chunk (steps of batches). The run uses every JAX
        device (``jaxshear.use_cpu_cores``): ``devices`` is refused.
    checkpoint: when to save the run's state beside the output (:class:`Checkpointing`;
        default ``Checkpointing()`` when writing: every few minutes, and on Ctrl-C), with a
        partial output each time; ``False``: never (a killed run starts over).
    write: write the Dataset to netCDF (atomically) at the output.
    resume: continue from the checkpoint beside the output (a longer scene extends it).
    samples: (start, stop), run only these samples of every size (a part, see merge).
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
    execution = Execution() if execution is None else execution
    if not isinstance(execution, Execution):
        raise TypeError(f"execution must be a jaxshear.Execution, got {execution!r}")
    if execution.devices is not None:
        raise RunError(
            "execution.devices applies to simulate: a run uses every JAX device "
            "(jaxshear.use_cpu_cores sets how many)"
        )
    batch_size, chunk = execution.batch_size, execution.chunk
    memory_budget, progress = execution.memory_budget, execution.progress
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
    tuning = {"batch_size": batch_size, "chunk": chunk, "samples": samples}
    tuning |= {"memory_budget": memory_budget, "log": log}
    if not write:
        sizes = autotuned(scene, sizes, **tuning)
        log_plan(log, sizes)
        return _Run(scene, sizes, chunk, None, None, progress, stop, None, samples).go()
    with output_lock(out):
        remove_stale_temporaries(out)
        store = Store(out)
        manifest = None
        if force:
            store.remove()
        else:
            current = up_to_date(out, scene, samples, store, keep_state)
            if current is not None:
                if log is not None:
                    log(
                        f"{out} is up to date (the finished result of this scene): nothing to "
                        "run; --force recomputes it"
                    )
                return current
            if store.exists():
                manifest = checkpoint_to_resume(store, out, scene, samples, resume)
            else:
                refuse_existing_output(out, scene, samples, resume)
        sizes = autotuned(scene, sizes, **tuning)
        log_plan(log, sizes)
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
            snapshot_last_refresh=s.snapshots.last_refresh,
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


# What parts of one experiment may differ in: their sizes, sample counts and lengths (a
# part split by size is a scene of its own sizes), and their names and outputs.
PART_FIELDS = ("sizes", "samples", "steps", "t_over_N", "name", "output")
