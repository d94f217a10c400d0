"""The ensemble entry point: vmap over samples, jit, batching and the host time loop.

This is the one place where the per-sample kernels of :mod:`jaxshear.dynamics` are
vmapped and jitted. Samples run in batches of ``batch_size`` (the last batch is padded
with repeats of its last sample, whose results are dropped), so one configuration
compiles a bounded number of functions whatever the run length, the seed or the number
of samples: the initial state, one chunk of up to ``chunk`` steps (the number of steps
is data), and the final measurement.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh
from jax.sharding import PartitionSpec as P

from jaxshear import dynamics, rng, transfer
from jaxshear.arithmetic import Arithmetic, levels_of_values, values_of_levels
from jaxshear.dynamics import Model
from jaxshear.lattice import Lattice
from jaxshear.observables import NAMES, OBSERVABLES, to_value
from jaxshear.recording import Recorder, time_grid

# --- compiled, vmapped kernels (model and chunk length are static) ------------------
# Batched layout: the sample axis of the field is axis 1, (L, B, Wc) for sites and
# (L - 1, B, S, Wc) for bonds, so that the column scan of the vmapped per-sample sweep
# slices its input without a transpose; every other state leaf has the sample axis first.
# The refresh scatter is written here at batch level with explicit sample indices: vmap of
# the per-sample scatter moves the sample axis first and transposes the whole field every
# step (measured: about 2x slower per step at N = 256, 64 samples).
FIELD_AXIS = 1
SAMPLES = "samples"  # mesh axis name: samples are split over devices


def _axes(state: dynamics.State) -> dynamics.State:
    """vmap axes of a batched state (None for the leaves the model does not carry)."""
    return dynamics.State(
        *(
            None if leaf is None else (FIELD_AXIS if name == "field" else 0)
            for name, leaf in zip(dynamics.State._fields, state, strict=True)
        )
    )


def _batched_step(model: Model, state: dynamics.State, keys, t):
    """One step of every sample of a batch (per-sample semantics: dynamics.step)."""
    lat = model.lattice
    axes = _axes(state)
    band = jax.vmap(lambda f: transfer.solve(lat, f), in_axes=FIELD_AXIS)(state.field)
    index = _batch_index(jax.vmap(lambda b: dynamics.band_index(lat, b))(band))
    levels = None
    if model.arithmetic.mode != "exact":
        levels = dynamics.band_levels(model, state.field, index)  # (B, cells)
    band_sum = jax.vmap(lambda b, lv: dynamics.band_sum_of(model, b, lv))(band, levels)
    records = jax.vmap(lambda st, b, s: dynamics.records_of(model, st, b, s), in_axes=(axes, 0, 0))(
        state, band, band_sum
    )
    new_levels = jax.vmap(lambda k: dynamics.draw(model, k, t))(keys)
    new = jax.vmap(
        lambda st, b, s, lv: dynamics.advance(model, st, b, s, lv),
        in_axes=(axes, 0, 0, 0),
        out_axes=axes,
    )(state, band, band_sum, new_levels)
    field = dynamics.refresh_field(model, state.field, index, new_levels)
    return new._replace(field=field), records


def _batch_index(index):
    """Per-sample band indices, each (B, cells), as an index into the batched field."""
    rows = jnp.broadcast_to(jnp.arange(index[0].shape[0])[:, None], index[0].shape)
    return (*index[:FIELD_AXIS], rows, *index[FIELD_AXIS:])


def _chunk_local(model: Model, chunk: int, state, seed, samples, t0, n):
    """Advance a batch by n <= chunk steps from t0 (n is data). Records: (B, chunk)."""
    keys = jax.vmap(lambda s: rng.sample_key(seed, s))(samples)
    buffers = {name: jnp.zeros((samples.shape[0], chunk), jnp.int64) for name in model.records}

    def body(i, carry):
        st, buf = carry
        st, rec = _batched_step(model, st, keys, t0 + i)
        buf = {k: jax.lax.dynamic_update_index_in_dim(buf[k], rec[k], i, 1) for k in buf}
        return st, buf

    return jax.lax.fori_loop(0, n, body, (state, buffers))


def _initial_local(model: Model, seed, samples):
    state = jax.vmap(lambda s: dynamics.initial_state(model, seed, s))(samples)
    return _relayout(state)


def _from_levels_local(model: Model, levels):
    return _relayout(jax.vmap(lambda lv: dynamics.state_from_levels(model, lv))(levels))


def _relayout(state):
    return state._replace(field=jnp.moveaxis(state.field, 0, FIELD_AXIS))


def _measure_local(model: Model, state):
    return jax.vmap(lambda st: dynamics.measure(model, st)[2], in_axes=(_axes(state),))(state)


def _state_specs(model: Model):
    spec = P(SAMPLES)
    field = P(*([None] * FIELD_AXIS), SAMPLES)
    return dynamics.State(
        field=field,
        total=spec if model.carries_total else None,
        prev_j=spec if model.carries_band else None,
        prev_k=spec if (model.carries_band and model.lattice.is_bond) else None,
    )


def chunk_jaxpr(model: Model, samples: int = 2, chunk: int = 16):
    """The jaxpr of one compiled chunk of ``chunk`` steps for a batch of ``samples`` (on
    one device): a diagnostic that shows what the compiled time step computes and carries
    for a model (only the state and records its observables need)."""
    with jax.enable_x64(True):
        ids = jnp.arange(samples)
        state = jax.eval_shape(functools.partial(_initial_local, model), jnp.int64(0), ids)
        fn = functools.partial(_chunk_local, model, chunk)
        return jax.make_jaxpr(fn)(state, jnp.int64(0), ids, jnp.int64(0), jnp.int64(chunk))


@functools.cache
def _kernels(model: Model, chunk: int, devices: tuple):
    """The jitted kernels of a model on a set of devices, samples split over them."""
    mesh = Mesh(np.array(devices), (SAMPLES,))
    st, s, rep = _state_specs(model), P(SAMPLES), P()

    def sharded(fn, in_specs, out_specs, donate=()):
        return jax.jit(
            jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False),
            donate_argnums=donate,
        )

    return {
        "initial": sharded(functools.partial(_initial_local, model), (rep, s), st),
        "from_levels": sharded(functools.partial(_from_levels_local, model), (s,), st),
        "chunk": sharded(
            functools.partial(_chunk_local, model, chunk),
            (st, rep, s, rep, rep),
            (st, s),
            donate=(0,),
        ),
        "measure": sharded(functools.partial(_measure_local, model), (st,), s),
    }


# --- results ------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class EnsembleResult:
    """Observables of an ensemble on the time grid, as NumPy arrays.

    t: (G,) recorded steps. values[name] / window[name]: (S, G) float64 per sample, the
    value at t and the average over the window (t_{g-1}, t] (NaN where missing: the
    Hamming distance at t = 0). samples: (S,) sample indices. snapshot_t: (P,) steps of
    the snapshots; snapshots: (Q, P, *public_shape) float64 densities of the Q samples
    ``snapshot_samples``, NaN off the lattice (None if none were asked). final_levels /
    final_total: the final field as
    integer levels in the public layout (-1 off the lattice) and its level sum, if asked.
    info: what produced the result.
    """

    t: np.ndarray
    values: dict
    window: dict
    samples: np.ndarray
    snapshot_t: np.ndarray
    snapshot_samples: np.ndarray
    snapshots: np.ndarray | None
    info: dict
    final_levels: np.ndarray | None = None
    final_total: np.ndarray | None = None

    def mean(self, name: str, window: bool = False) -> np.ndarray:
        """Ensemble mean on the grid (summed over samples in sample order)."""
        return (self.window if window else self.values)[name].mean(axis=0)

    def sem(self, name: str, window: bool = False) -> np.ndarray:
        """Standard error of the ensemble mean (NaN for one sample)."""
        data = (self.window if window else self.values)[name]
        if data.shape[0] < 2:
            return np.full(data.shape[1], np.nan)
        return data.std(axis=0, ddof=1) / math.sqrt(data.shape[0])


def _check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def _initial_levels(lat: Lattice, field, n_samples: int, bits: int) -> np.ndarray:
    """Validated user field(s) -> internal-layout levels, shape (n_samples, *internal)."""
    arr = np.asarray(field)
    if arr.shape == lat.public_shape:
        arr = np.broadcast_to(arr, (n_samples, *lat.public_shape))
    if arr.shape != (n_samples, *lat.public_shape):
        raise ValueError(
            f"initial_field must have shape {lat.public_shape} or "
            f"{(n_samples, *lat.public_shape)}, got {arr.shape}"
        )
    if not np.issubdtype(arr.dtype, np.floating):
        raise TypeError(f"initial_field must hold floats in [0, 1), got dtype {arr.dtype}")
    internal = lat.to_internal(arr.astype(np.float64))
    bad = ~np.isfinite(internal) | (internal < 0) | (internal >= 1)
    if bad.any():
        raise ValueError(
            f"initial_field must be finite and in [0, 1) on every lattice cell, got "
            f"{internal[bad].flat[0]!r}"
        )
    return levels_of_values(internal, bits)


def simulate(
    lattice: str = "square",
    disorder: str = "site",
    size: int | None = None,
    *,
    length: int | None = None,
    width: int | None = None,
    samples: int = 1,
    steps: int = 0,
    seed: int = 0,
    arithmetic: str = "exact",
    bits: int | None = None,
    observables=NAMES,
    initial_field=None,
    snapshot_steps=(),
    snapshot_samples=None,
    linear_until: int = 10,
    points_per_decade: int = 10,
    batch_size: int | None = None,
    chunk: int = 256,
    first_sample: int = 0,
    return_final: bool = False,
    progress=None,
    devices=None,
) -> EnsembleResult:
    """Run an ensemble of the shear-band dynamics and return its observables.

    Parameters
    ----------
    lattice, disorder : see :mod:`jaxshear.lattice`.
    size : N, meaning L = W = N; or give ``length`` (L) and ``width`` (W).
    samples : number of independent samples, with indices first_sample + 0..samples-1.
    steps : number of refreshes; observables are recorded at grid times 0..steps
        (t = steps measures the final field without refreshing it).
    seed : integer in [0, 2**63); sample i's randomness depends on (seed, i) only.
    arithmetic, bits : see :mod:`jaxshear.arithmetic` (default exact, 20 bits).
    observables : subset of ``jaxshear.OBSERVABLES``; only these are computed.
    initial_field : optional densities in [0, 1), public layout, one field for all
        samples or one per sample (leading axis); each value is mapped to its k-bit bin.
    snapshot_steps : steps t at which the field (after t refreshes) is saved.
    snapshot_samples : sample indices whose snapshots are kept (default: all).
    linear_until, points_per_decade : the time grid (:func:`jaxshear.time_grid`).
    batch_size : samples per compiled batch (default: all).
    chunk : steps per compiled chunk of the time loop.
    return_final : also return the final field's levels and level sums.
    progress : optional callable, called with the number of steps each chunk advanced.
    devices : JAX devices to split the samples over (default: all of ``jax.devices()``).
        On CPU, JAX shows one device unless asked for more before it starts, e.g.
        ``jax.config.update("jax_num_cpu_devices", os.cpu_count())`` (the CLI does this).
        Results do not depend on the devices.
    """
    if size is not None:
        if length is not None or width is not None:
            raise ValueError("give either size or length and width, not both")
        length = width = size
    if length is None or width is None:
        raise ValueError("give size, or both length and width")
    lat = Lattice(lattice, disorder, length, width)
    model = Model(lat, Arithmetic(arithmetic, bits), tuple(observables))
    samples = _check_int("samples", samples, 1)
    steps = _check_int("steps", steps, 0)
    if steps > rng.MAX_STEP:
        raise ValueError(f"steps must be <= {rng.MAX_STEP}, got {steps}")
    seed = _check_int("seed", seed, 0)
    if seed > rng.MAX_SEED:
        raise ValueError(f"seed must be < 2**63, got {seed}")
    first_sample = _check_int("first_sample", first_sample, 0)
    if first_sample + samples > 2**32:
        raise ValueError(f"sample indices must be < 2**32, got up to {first_sample + samples}")
    chunk = _check_int("chunk", chunk, 1)
    batch = samples if batch_size is None else _check_int("batch_size", batch_size, 1)
    devices = tuple(jax.devices() if devices is None else devices)
    if not devices:
        raise ValueError("devices must hold at least one device")
    # a batch holds a whole number of samples per device (padding repeats a sample);
    # a batch smaller than the device count uses as many devices as it has samples
    batch = min(batch, samples)
    devices = devices[:batch]
    padded_batch = -(-batch // len(devices)) * len(devices)
    grid = time_grid(steps, linear_until, points_per_decade)
    snaps = np.unique(np.asarray(snapshot_steps, dtype=np.int64).reshape(-1))
    if snaps.size and (snaps.min() < 0 or snaps.max() > steps):
        raise ValueError(f"snapshot_steps must lie in [0, steps={steps}], got {snaps.tolist()}")
    ids_all = first_sample + np.arange(samples, dtype=np.int64)
    if snapshot_samples is None:
        snap_ids = ids_all
    else:
        snap_ids = np.asarray(snapshot_samples, dtype=np.int64).reshape(-1)
        missing = np.setdiff1d(snap_ids, ids_all)
        if missing.size:
            raise ValueError(
                f"snapshot_samples must be among the samples {first_sample}.."
                f"{first_sample + samples - 1}, got {missing.tolist()}"
            )
    arith = model.arithmetic
    levels0 = None
    if initial_field is not None:
        levels0 = _initial_levels(lat, initial_field, samples, arith.bits)

    runs = []
    with jax.enable_x64(True):
        seed_arr = jnp.asarray(seed, jnp.int64)
        for start in range(0, samples, batch):
            stop = min(start + batch, samples)
            pad = padded_batch - (stop - start)
            ids = np.concatenate([ids_all[start:stop], np.repeat(ids_all[stop - 1], pad)])
            kernels = _kernels(model, chunk, devices)
            if levels0 is None:
                state = kernels["initial"](seed_arr, jnp.asarray(ids))
            else:
                lv = np.concatenate([levels0[start:stop], np.repeat(levels0[stop - 1 :], pad, 0)])
                state = kernels["from_levels"](jnp.asarray(lv))
            run = _BatchRun(model, kernels, chunk, seed_arr, ids, stop - start, state, grid)
            snap_rows = np.flatnonzero(np.isin(ids[: stop - start], snap_ids))
            for t_stop in [*snaps.tolist(), steps]:
                run.advance(t_stop, progress)
                if t_stop in snaps and t_stop not in run.snapshots:
                    run.snapshots[t_stop] = run.fields()[snap_rows]
            run.finish()
            runs.append(run)
    snap_ids = np.intersect1d(ids_all, snap_ids) if snaps.size else ids_all[:0]
    return _assemble(
        model, grid, snaps, runs, ids_all, snap_ids, seed, steps, return_final, devices
    )


class _BatchRun:
    """Host time loop of one padded batch of samples (the first ``keep`` are real)."""

    def __init__(self, model, kernels, chunk, seed_arr, ids, keep, state, grid):
        self.model, self.kernels, self.chunk, self.seed_arr = model, kernels, chunk, seed_arr
        self.ids, self.keep, self.state = jnp.asarray(ids), keep, state
        max_record = model.lattice.n_cells * model.arithmetic.max_level
        self.recorder = Recorder(grid, len(ids), model.records, max_record)
        self.t = 0
        self.chunk_calls = 0  # compiled chunks run (none for a zero-step run)
        self.snapshots: dict[int, np.ndarray] = {}

    def advance(self, stop: int, progress=None) -> None:
        """Run chunks until t == stop."""
        while self.t < stop:
            n = min(self.chunk, stop - self.t)
            self.state, out = self.kernels["chunk"](
                self.state,
                self.seed_arr,
                self.ids,
                jnp.int64(self.t),
                jnp.int64(n),
            )
            self.recorder.add(self.t, n, {k: np.asarray(v) for k, v in out.items()})
            self.t += n
            self.chunk_calls += 1
            if progress is not None:
                progress(n)

    def finish(self) -> None:
        """Record the final field (t = steps) without refreshing it."""
        out = self.kernels["measure"](self.state)
        self.recorder.add(self.t, 1, {k: np.asarray(v)[:, None] for k, v in out.items()})

    def per_sample(self, table: dict, record: str) -> np.ndarray:
        return table[record][: self.keep]

    def fields(self) -> np.ndarray:
        """The stored fields of the batch, sample axis first (B, *internal_shape)."""
        return np.moveaxis(np.asarray(self.state.field), FIELD_AXIS, 0)


def _assemble(model, grid, snaps, runs, ids_all, snap_ids, seed, steps, return_final, devices):
    lat, arith = model.lattice, model.arithmetic
    kw = {
        "bits": arith.bits,
        "band_cells": lat.band_cells,
        "off_cells": lat.n_cells - lat.band_cells,
    }
    lengths = np.diff(grid, prepend=-1)
    values, window = {}, {}
    for name in model.observables:
        record = OBSERVABLES[name].record
        raw_v = np.concatenate([r.per_sample(r.recorder.value, record) for r in runs])
        raw_w = np.concatenate([r.per_sample(r.recorder.window, record) for r in runs])
        v = to_value(name, raw_v, 1, **kw)
        w = to_value(name, raw_w, lengths, **kw)
        if record == "hamming":
            v[:, grid == 0] = np.nan
            w[:, grid == 0] = np.nan
        values[name], window[name] = v, w

    def density(stored):
        return lat.to_public(values_of_levels(arith.decode(np.asarray(stored)), arith.bits))

    snapshots = None
    if snaps.size:
        snapshots = np.concatenate(
            [np.stack([density(r.snapshots[int(t)]) for t in snaps], axis=1) for r in runs]
        )
    final_levels = final_total = None
    if return_final:
        final_levels = np.concatenate(
            [lat.to_public(arith.decode(r.fields()[: r.keep]), fill=-1) for r in runs]
        ).astype(np.int64)
        if model.carries_total:
            final_total = np.concatenate([np.asarray(r.state.total)[: r.keep] for r in runs])
    info = {
        "lattice": lat.kind,
        "disorder": lat.disorder,
        "length": lat.length,
        "width": lat.width,
        "arithmetic": arith.mode,
        "bits": arith.bits,
        "path_dtype": np.dtype(model.dtype).name,
        "seed": seed,
        "steps": steps,
        "jax_version": jax.__version__,
        "prng_impl": rng.PRNG_IMPL,
        "backend": jax.default_backend(),
        "devices": len(devices),
        "chunk_calls": sum(r.chunk_calls for r in runs),
    }
    return EnsembleResult(
        t=grid,
        values=values,
        window=window,
        samples=ids_all,
        snapshot_t=snaps,
        snapshot_samples=snap_ids,
        snapshots=snapshots,
        info=info,
        final_levels=final_levels,
        final_total=final_total,
    )
