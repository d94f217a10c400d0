"""The host loop: an :class:`Ensemble` of one lattice size runs its samples in batches,
one after another, each in chunks of compiled steps (:mod:`jaxshear.ensemble.kernels`), recording
its observables on the time grid (:mod:`jaxshear.dynamics.recording`), with the hooks the runner
uses to checkpoint (export and import of a batch's full state)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear import dynamics
from jaxshear.core import rng
from jaxshear.dynamics import Model
from jaxshear.dynamics.recording import Recorder, time_grid
from jaxshear.ensemble import autotune
from jaxshear.ensemble.kernels import kernels
from jaxshear.ensemble.memory import (
    batch_cache_bytes,
    carry_notes,
    default_budget,
    device_available_bytes,
    device_bytes,
    even_batch,
    largest_batch,
)
from jaxshear.ensemble.options import Execution, Record, check_int
from jaxshear.ensemble.results import EnsembleResult, assemble


def _initial_levels(model: Model, field, n_samples: int) -> np.ndarray:
    """Validated user field(s) -> internal-layout levels, shape (n_samples, *internal)."""
    lat = model.lattice
    arr = np.asarray(field)
    if arr.shape == lat.public_shape:
        arr = np.broadcast_to(arr, (n_samples, *lat.public_shape))
    if arr.shape != (n_samples, *lat.public_shape):
        raise ValueError(
            f"initial_field must have shape {lat.public_shape} or "
            f"{(n_samples, *lat.public_shape)}, got {arr.shape}"
        )
    if not np.issubdtype(arr.dtype, np.floating):
        raise TypeError(f"initial_field must hold floats, got dtype {arr.dtype}")
    internal = lat.to_internal(arr.astype(np.float64))
    bits = model.arithmetic.bits
    lo, hi = model.initial.support(bits)
    if model.initial.name == "uniform":
        bad = ~np.isfinite(internal) | (internal < 0) | (internal >= 1)
        rule = "finite and in [0, 1)"
    else:
        step = 2.0 ** -model.grid[0]
        bad = ~np.isfinite(internal) | (internal < lo - step) | (internal > hi + step)
        rule = f"finite and in the support [{lo:g}, {hi:g}] of the initial distribution"
    if bad.any():
        raise ValueError(
            f"initial_field must be {rule} on every lattice cell, got {internal[bad].flat[0]!r}"
        )
    levels = model.levels_of(internal)
    return np.clip(levels, model.initial.min_level(bits), model.initial.max_level(bits))


class Ensemble:
    """A validated ensemble of one lattice size, run batch after batch on the devices.

    :func:`jaxshear.simulate` is ``Ensemble(...).run()`` then ``.result()``. The runner
    uses the hooks of :meth:`run` to checkpoint: :meth:`export_batch` gives a batch's full
    state as plain NumPy arrays and :meth:`import_batch` restores it, possibly for a
    longer run. ``model``: a validated Model (for example a scene's ``scene.model(N)``);
    samples, steps, seed, initial_field and first_sample as for :func:`simulate`;
    ``record`` (:class:`jaxshear.ensemble.options.Record`) and ``execution``
    (:class:`jaxshear.ensemble.options.Execution`). ``keep_states=False`` frees each batch's final
    state once it is measured (memory then stays that of one batch, whatever the number of
    samples; :meth:`export_batch` and ``result(return_final=True)`` need the states).
    """

    def __init__(
        self,
        model: Model,
        *,
        samples=1,
        steps=0,
        seed=0,
        record: Record | None = None,
        execution: Execution | None = None,
        initial_field=None,
        first_sample=0,
        keep_states=True,
    ):
        if not isinstance(model, Model):
            raise TypeError(f"model must be a jaxshear Model, got {type(model).__name__}")
        record = Record() if record is None else record
        execution = Execution() if execution is None else execution
        if not isinstance(record, Record):
            raise TypeError(f"record must be a jaxshear Record, got {type(record).__name__}")
        if not isinstance(execution, Execution):
            raise TypeError(
                f"execution must be a jaxshear Execution, got {type(execution).__name__}"
            )
        if isinstance(execution.progress, bool):
            raise ValueError(
                f"progress={execution.progress} asks for a bar, which jaxshear.run draws; "
                "simulate and ground_states take a callable, given (steps done, steps in all)"
            )
        self.model, self.record, self.execution = model, record, execution
        self.keep_states = keep_states
        samples = check_int("samples", samples, 1)
        self.steps = steps = check_int("steps", steps, 0)
        if steps > rng.MAX_STEP:
            raise ValueError(f"steps must be <= {rng.MAX_STEP}, got {steps}")
        self.seed = seed = check_int("seed", seed, 0)
        if seed > rng.MAX_SEED:
            raise ValueError(f"seed must be < 2**63, got {seed}")
        first_sample = check_int("first_sample", first_sample, 0)
        if first_sample + samples > 2**32:
            raise ValueError(f"sample indices must be < 2**32, got up to {first_sample + samples}")
        self.chunk = execution.chunk
        devices = jax.devices() if execution.devices is None else execution.devices
        devices = tuple(devices)
        budget = execution.memory_budget
        if budget is not None and largest_batch(model, budget, self.chunk, 1) < 1:
            raise ValueError(
                f"memory_budget {budget:g} bytes is less than one sample needs on a device "
                f"({device_bytes(model, 1, self.chunk)} bytes at chunk={self.chunk})"
                f"{carry_notes(model)}"
            )
        if execution.batch_size is None:
            if batch_cache_bytes(devices) is None and budget is None:
                budget = default_budget(device_available_bytes(devices))  # accelerators
            batch, self.batch_source = autotune.default_batch(
                model, samples, devices, self.chunk, budget, timer=time_batch, steps=steps
            )
        else:
            batch, self.batch_source = execution.batch_size, "given (Execution.batch_size)"
        # a batch holds a whole number of samples per device (padding repeats a sample);
        # a batch smaller than the device count uses as many devices as it has samples
        # equal batches (one compiled shape): the same count of batches, evenly filled
        self.batch = batch = even_batch(batch, samples)
        self.devices = devices[:batch]
        self.grid = time_grid(steps, record.linear_until, record.points_per_decade)
        snaps = np.asarray(record.snapshot_steps, dtype=np.int64)
        if snaps.size and (snaps.min() < 0 or snaps.max() > steps):
            raise ValueError(f"snapshot_steps must lie in [0, steps={steps}], got {snaps.tolist()}")
        self.snaps = snaps
        self.ids = first_sample + np.arange(samples, dtype=np.int64)
        if record.snapshot_samples is None:
            snap_ids = self.ids
        else:
            snap_ids = np.asarray(record.snapshot_samples, dtype=np.int64)
            missing = np.setdiff1d(snap_ids, self.ids)
            if missing.size:
                raise ValueError(
                    f"snapshot_samples must be among the samples {first_sample}.."
                    f"{first_sample + samples - 1}, got {missing.tolist()}"
                )
        self.snap_ids = np.intersect1d(self.ids, snap_ids) if snaps.size else self.ids[:0]
        self.last_refresh = record.snapshot_last_refresh
        if self.last_refresh and not any(c.name == "refresh_times" for c in model.carries):
            raise ValueError(
                "snapshot_last_refresh: the model does not carry the cells' refresh times; "
                "add an observable that reads them (age_distribution or persistence)"
            )
        self.levels0 = None
        if initial_field is not None:
            self.levels0 = _initial_levels(model, initial_field, samples)
        self.ranges = [(a, min(a + batch, samples)) for a in range(0, samples, batch)]
        self.runs: dict[int, _BatchRun] = {}

    # --- running ----------------------------------------------------------------------
    def run(self, progress=None, after_chunk=None, after_batch=None, stop=None) -> bool:
        """Run every batch to the end; returns False if ``stop()`` asked to stop early.

        progress(n): steps each chunk advanced (default: the execution's ``progress``
        given (steps done, steps in all), in steps of batches). after_chunk(i): after
        each chunk of batch i (a checkpoint hook). after_batch(i): when batch i is
        finished. stop(): polled after each chunk; True ends the run at a chunk boundary.
        """
        if progress is None and callable(self.execution.progress):
            report, total = self.execution.progress, len(self.ranges) * self.steps
            done = [sum(r.t for r in self.runs.values())]

            def progress(n):
                done[0] += n
                report(done[0], total)

        with jax.enable_x64(True):
            for i in range(len(self.ranges)):
                run = self.runs.get(i) or self._fresh(i)
                self.runs[i] = run
                if run.finished:
                    continue
                for t_stop in [*self.snaps.tolist(), self.steps]:
                    while run.t < t_stop:
                        run.advance(min(run.t + self.chunk, t_stop), progress)
                        if t_stop in self.snaps and run.t == t_stop:
                            run.take_snapshot()
                        if after_chunk is not None:
                            after_chunk(i)
                        if stop is not None and stop():
                            return False
                    if t_stop in self.snaps and t_stop not in run.snapshots:
                        run.take_snapshot()  # a snapshot at t = 0, or at a restored t
                run.finish()
                if after_batch is not None:
                    after_batch(i)
        return True

    def _kernels(self):
        return kernels(self.model, self.chunk, self.devices)

    def _padded(self, i):
        """(start, stop, pad): every batch is padded to the same multiple of the device
        count, so that all batches share one compiled shape."""
        start, stop = self.ranges[i]
        n_dev = len(self.devices)
        pad = -(-self.batch // n_dev) * n_dev - (stop - start)
        return start, stop, pad

    def _fresh(self, i) -> _BatchRun:
        start, stop, pad = self._padded(i)
        ids = np.concatenate([self.ids[start:stop], np.repeat(self.ids[stop - 1], pad)])
        kernels = self._kernels()
        seed = jnp.asarray(self.seed, jnp.int64)
        if self.levels0 is None:
            state = kernels["initial"](seed, jnp.asarray(ids))
        else:
            lv = self.levels0[start:stop]
            lv = np.concatenate([lv, np.repeat(lv[-1:], pad, 0)])
            state = kernels["from_levels"](jnp.asarray(lv))
        return _BatchRun(self, i, ids, stop - start, state)

    # --- checkpoints --------------------------------------------------------------------
    def export_batch(self, i: int) -> dict:
        """The full state of batch i as NumPy arrays (real samples only, sample axis
        first), with its records and snapshots: what :meth:`import_batch` needs."""
        run = self.runs[i]
        out = {"t": np.int64(run.t), "ids": run.ids_np[: run.keep]}
        field = np.moveaxis(np.asarray(run.state.field), dynamics.field_axis(self.model), 0)
        out["state.field"] = field[: run.keep]
        for name, leaf in run.state.carry.items():  # the pyramid is derived: not saved
            out[f"state.{name}"] = np.asarray(leaf)[: run.keep]
        for k, v in run.recorder.rows(run.keep).to_arrays().items():
            out[f"rec.{k}"] = v
        for t, f in run.snapshots.items():
            out[f"snap.{t}"] = f
        for t, f in run.refresh_snapshots.items():
            out[f"lastref.{t}"] = f
        return out

    def import_batch(self, i: int, arrays: dict) -> None:
        """Restore batch i from :meth:`export_batch` arrays, possibly saved by a run of the
        same ensemble with fewer steps (then it continues to this ensemble's length)."""
        start, stop, pad = self._padded(i)
        ids = np.asarray(arrays["ids"])
        if not np.array_equal(ids, self.ids[start:stop]):
            raise ValueError(
                f"batch {i} holds samples {ids.tolist()}, expected {self.ids[start:stop].tolist()}"
            )
        t = int(arrays["t"])
        if t > self.steps:
            raise ValueError(f"batch {i} has run {t} steps, more than this run's {self.steps}")
        kernels = self._kernels()
        sharding = kernels["state_sharding"]

        def leaf(name, sh, axis=0):
            arr = arrays.get(f"state.{name}")
            if arr is None:
                raise ValueError(f"batch {i} lacks the state's {name!r} (state.{name})")
            arr = np.concatenate([arr, np.repeat(arr[-1:], pad, 0)])
            return jax.device_put(np.moveaxis(arr, 0, axis), sh)

        with jax.enable_x64(True):
            state = dynamics.State(
                field=leaf("field", sharding.field, dynamics.field_axis(self.model)),
                carry={name: leaf(name, sh) for name, sh in sharding.carry.items()},
            )
            if self.model.lattice.is_hierarchical:
                state = kernels["derive"](state)
        rec = Recorder.from_arrays(
            {k[4:]: v for k, v in arrays.items() if k.startswith("rec.")},
            self.model.record_shapes,
            self.model.missing_records,
        )
        if not np.array_equal(rec.grid, self.grid):
            rec = rec.regrid(self.grid)
        rec = rec.padded(stop - start + pad)
        full_ids = np.concatenate([ids, np.repeat(ids[-1], pad)])
        run = _BatchRun(self, i, full_ids, stop - start, state, recorder=rec, t=t)
        for key, f in arrays.items():
            if key.startswith("snap."):
                run.snapshots[int(key[5:])] = f
            elif key.startswith("lastref."):
                run.refresh_snapshots[int(key[8:])] = f
        self.runs[i] = run

    # --- results ------------------------------------------------------------------------
    def result(self, return_final: bool = False, partial: bool = False) -> EnsembleResult:
        """The observables so far. ``partial``: allow unfinished or missing batches (their
        unrecorded entries are NaN and the ensemble statistics use the samples recorded)."""
        runs = [self.runs.get(i) for i in range(len(self.ranges))]
        if not partial and not all(r is not None and r.finished for r in runs):
            raise RuntimeError("the ensemble has not finished; use partial=True")
        if return_final and not self.keep_states:
            raise ValueError("return_final needs the final states: use keep_states=True")
        return assemble(self, runs, return_final)


def time_batch(model, chunk: int, devices, per_device: int, repeats=3, seconds=0.1) -> float:
    """Cell-updates per second of the host loop with ``per_device`` samples on each of
    ``devices`` (the batch autotuner's measurement, :mod:`jaxshear.ensemble.autotune`): one batch
    advanced as a run advances it (the compiled chunk, its records brought to the host and
    added to the recorder), the median of ``repeats`` timed runs of about ``seconds``
    each (whole chunks, or the steps of part of one where a chunk takes longer), after a
    step that compiles and a few that set the length of a timed run. Samples of seed 0."""
    import statistics
    import time

    batch = per_device * len(devices)
    ens = Ensemble(
        model,
        samples=batch,
        steps=rng.MAX_STEP,
        execution=Execution(batch_size=batch, chunk=chunk, devices=tuple(devices)),
        keep_states=False,
    )
    with jax.enable_x64(True):
        run = ens._fresh(0)

        def advance(steps: int) -> float:
            start = time.perf_counter()
            run.advance(run.t + steps)
            return time.perf_counter() - start

        advance(1)  # compiles (the number of steps of a chunk is data)
        probe = min(chunk, 4)
        per_step = max(advance(probe) / probe, 1e-9)
        if per_step * chunk <= seconds:
            steps = chunk * max(1, round(seconds / (per_step * chunk)))
        else:
            steps = max(1, min(chunk, round(seconds / per_step)))
        wall = statistics.median(advance(steps) for _ in range(repeats))
    return batch * steps * model.lattice.n_cells / wall


class _BatchRun:
    """Host time loop of one padded batch of samples (the first ``keep`` are real)."""

    def __init__(self, ens: Ensemble, index, ids, keep, state, recorder=None, t=0):
        self.ens, self.index = ens, index
        self.ids_np = np.asarray(ids)
        self.ids, self.keep, self.state = jnp.asarray(ids), keep, state
        model = ens.model
        self.recorder = recorder or Recorder(
            ens.grid, len(ids), model.record_shapes, model.max_record, model.missing_records
        )
        self.t = t
        self.chunk_calls = 0  # compiled chunks run (none for a zero-step run)
        self.snapshots: dict[int, np.ndarray] = {}
        self.refresh_snapshots: dict[int, np.ndarray] = {}  # the last-refresh steps
        self.final: dict | None = None

    @property
    def finished(self) -> bool:
        return self.final is not None

    def advance(self, stop: int, progress=None) -> None:
        """Run chunks until t == stop. The observables computed at the grid points only
        (the chunk does not record them) are measured on the state at every grid point,
        which the chunks then end at: their record of that step, zero at the others."""
        kernels = self.ens._kernels()
        seed = jnp.asarray(self.ens.seed, jnp.int64)
        points = self.ens.model.point_records
        grid = self.ens.grid
        while self.t < stop:
            n = min(self.ens.chunk, stop - self.t)
            measured = None
            if points:
                later = grid[grid > self.t]
                if later.size:
                    n = min(n, int(later[0]) - self.t)
                if np.any(grid == self.t):
                    got = kernels["measure"](self.state, seed, self.ids, jnp.int64(self.t))
                    measured = {k: np.asarray(got[k]) for k in points}
            self.state, out = kernels["chunk"](
                self.state, seed, self.ids, jnp.int64(self.t), jnp.int64(n)
            )
            out = {k: np.asarray(v) for k, v in out.items()}
            self.recorder.add(self.t, n, out, at=measured)
            self.t += n
            self.chunk_calls += 1
            if progress is not None:
                progress(n)

    def take_snapshot(self) -> None:
        rows = np.flatnonzero(np.isin(self.ids_np[: self.keep], self.ens.snap_ids))
        self.snapshots[self.t] = self.fields()[rows]
        if self.ens.last_refresh:  # the carry's leaves have the sample axis first
            self.refresh_snapshots[self.t] = np.asarray(self.state.carry["last_refresh"])[rows]

    def finish(self) -> None:
        """Measure the final field (t = steps) without refreshing it."""
        seed = jnp.asarray(self.ens.seed, jnp.int64)
        out = self.ens._kernels()["measure"](self.state, seed, self.ids, jnp.int64(self.t))
        self.final = {k: np.asarray(v) for k, v in out.items()}
        if not self.ens.keep_states:
            self.state = None  # its records and snapshots are all that is kept

    def tables(self) -> Recorder:
        """The records including the final measurement (a copy when finished)."""
        if self.final is None:
            return self.recorder
        model = self.ens.model
        rec = Recorder.from_arrays(
            self.recorder.to_arrays(), model.record_shapes, model.missing_records
        )
        rec.add(self.t, 1, {k: v[:, None] for k, v in self.final.items()})
        return rec

    def fields(self) -> np.ndarray:
        """The stored fields of the batch, sample axis first (B, *internal_shape)."""
        return np.moveaxis(np.asarray(self.state.field), dynamics.field_axis(self.ens.model), 0)
