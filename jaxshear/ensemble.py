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
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from jaxshear import dynamics, memory, rng
from jaxshear.arithmetic import Arithmetic
from jaxshear.distributions import UNIFORM, Family
from jaxshear.dynamics import Model
from jaxshear.lattice import lattice_of
from jaxshear.observables import DEFAULT, MISSING_AT_ZERO, OBSERVABLES, to_value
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


def field_axis(model: Model) -> int:
    """Sample axis of the batched field: 1 on the square and tilted lattices (see above),
    0 on the hierarchical lattice (whose step is a plain vmap of the per-sample step)."""
    return 0 if model.lattice.is_hierarchical else FIELD_AXIS


def _axes(model: Model, state: dynamics.State) -> dynamics.State:
    """vmap axes of a batched state (None for the leaves the model does not carry)."""
    return dynamics.State(
        *(
            None if leaf is None else (field_axis(model) if name == "field" else 0)
            for name, leaf in zip(dynamics.State._fields, state, strict=True)
        )
    )


def _batched_step(model: Model, state: dynamics.State, keys, t):
    """One step of every sample of a batch (per-sample semantics: dynamics.step)."""
    lat = model.lattice
    if lat.is_hierarchical:
        return jax.vmap(lambda st, k: dynamics.step(model, st, k, t))(state, keys)
    axes = _axes(model, state)
    band = jax.vmap(model.solve, in_axes=FIELD_AXIS)(state.field)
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
    return _relayout(model, state)


def _from_levels_local(model: Model, levels):
    return _relayout(model, jax.vmap(lambda lv: dynamics.state_from_levels(model, lv))(levels))


def _derive_local(model: Model, state):
    """Recompute the derived state (the hierarchical pyramid) of restored states."""
    axes = _axes(model, state)
    return jax.vmap(
        lambda st: dynamics.with_pyramid(model, st),
        in_axes=(axes,),
        out_axes=_axes(model, state._replace(pyramid=0)),
    )(state)


def _relayout(model: Model, state):
    return state._replace(field=jnp.moveaxis(state.field, 0, field_axis(model)))


def _measure_local(model: Model, state):
    return jax.vmap(lambda st: dynamics.measure(model, st)[2], in_axes=(_axes(model, state),))(
        state
    )


def _state_specs(model: Model):
    spec = P(SAMPLES)
    field = P(*([None] * field_axis(model)), SAMPLES)
    lat = model.lattice
    return dynamics.State(
        field=field,
        total=spec if model.carries_total else None,
        prev_j=spec if model.carries_band else None,
        prev_k=spec if (model.carries_band and lat.is_bond and not lat.is_hierarchical) else None,
        pyramid=spec if lat.is_hierarchical else None,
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

    shardings = dynamics.State(
        *(None if spec is None else NamedSharding(mesh, spec) for spec in st)
    )
    return {
        "state_sharding": shardings,
        "initial": sharded(functools.partial(_initial_local, model), (rep, s), st),
        "from_levels": sharded(functools.partial(_from_levels_local, model), (s,), st),
        "chunk": sharded(
            functools.partial(_chunk_local, model, chunk),
            (st, rep, s, rep, rep),
            (st, s),
            donate=(0,),
        ),
        "measure": sharded(functools.partial(_measure_local, model), (st,), s),
        "derive": sharded(
            functools.partial(_derive_local, model), (st._replace(pyramid=None),), st
        ),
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

    def concatenate(self, others) -> EnsembleResult:
        """This result and ``others`` (later samples of the same ensemble) as one."""
        parts = [self, *others]
        snaps = None
        if self.snapshots is not None:
            snaps = np.concatenate([p.snapshots for p in parts])
        return dataclasses.replace(
            self,
            values={k: np.concatenate([p.values[k] for p in parts]) for k in self.values},
            window={k: np.concatenate([p.window[k] for p in parts]) for k in self.window},
            samples=np.concatenate([p.samples for p in parts]),
            snapshot_samples=np.concatenate([p.snapshot_samples for p in parts]),
            snapshots=snaps,
        )

    def mean(self, name: str, window: bool = False) -> np.ndarray:
        """Ensemble mean on the grid (summed over samples in sample order; entries not
        recorded, NaN, are left out)."""
        return _nan_stats((self.window if window else self.values)[name])[0]

    def sem(self, name: str, window: bool = False) -> np.ndarray:
        """Standard error of the ensemble mean (NaN with fewer than two samples)."""
        return _nan_stats((self.window if window else self.values)[name])[1]


def _check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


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


def family_of(spec, where: str) -> Family:
    """A Family from a Family, a family name, or a dict {"family": name, **params}."""
    if spec is None:
        return UNIFORM
    if isinstance(spec, Family):
        return spec
    if isinstance(spec, str):
        return Family.make(spec, where=where)
    if isinstance(spec, dict):
        params = dict(spec)
        return Family.make(params.pop("family", "uniform"), where=where, **params)
    raise TypeError(f"{where} must be a distribution name, a dict or a Family, got {spec!r}")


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
    observables=DEFAULT,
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
    branches: int = 2,
    segments: int = 2,
    initial=None,
    refresh=None,
    objective: str = "min",
    start_row: int | None = None,
    end_row: int | None = None,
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
    batch_size : samples per compiled batch (default: :func:`auto_batch`, a working set
        of about 4 MiB per device (CACHE_TARGET), or at least MIN_COLUMN_WORK sites per
        column kernel).
    chunk : steps per compiled chunk of the time loop.
    return_final : also return the final field's levels and level sums.
    progress : optional callable, called with the number of steps each chunk advanced.
    devices : JAX devices to split the samples over (default: all of ``jax.devices()``).
        On CPU, JAX shows one device unless asked for more before it starts:
        :func:`jaxshear.use_cpu_cores` (the CLI calls it). Results do not depend on the
        devices.
    branches, segments : b and s of the hierarchical lattice (size N = s**n, width b**n;
        give ``size`` N, the width follows).
    initial, refresh : distributions of the initial and the fresh densities (refresh
        defaults to initial): a name, a
        dict {"family": name, **parameters} or a :class:`jaxshear.distributions.Family`
        (default uniform on [0, 1)).
    objective : "min" (the model) or "max" (the band maximises the summed density).
    start_row, end_row : fixed ends of the band (point-to-line: start_row; point-to-point:
        both; default free).
    """
    ens = Ensemble(
        lattice,
        disorder,
        size,
        length=length,
        width=width,
        samples=samples,
        steps=steps,
        seed=seed,
        arithmetic=arithmetic,
        bits=bits,
        observables=observables,
        initial_field=initial_field,
        snapshot_steps=snapshot_steps,
        snapshot_samples=snapshot_samples,
        linear_until=linear_until,
        points_per_decade=points_per_decade,
        batch_size=batch_size,
        chunk=chunk,
        first_sample=first_sample,
        devices=devices,
        branches=branches,
        segments=segments,
        initial=initial,
        refresh=refresh,
        objective=objective,
        start_row=start_row,
        end_row=end_row,
        keep_states=return_final,
    )
    ens.run(progress=progress)
    return ens.result(return_final=return_final)


CACHE_TARGET = 4 * 2**20  # bytes of working set per device for the default batch size


def working_set_bytes(model: Model, chunk: int = 256) -> int:
    """Bytes one sample of a batch touches at every step (what :func:`auto_batch` keeps
    near the cores' caches): the field (stored densities), the int8 choices of one
    sweep, the front with its ghost cells, and the per-step record buffers of a chunk.
    Not the memory a batch needs: see :func:`bytes_per_sample`."""
    lat = model.lattice
    item = np.dtype(model.dtype).itemsize
    field = lat.n_cells * item
    choices = lat.length * lat.compact_width
    if lat.is_hierarchical:  # the block pyramid: costs and int8 choices, levels 0..n-1
        blocks = sum((lat.segments * lat.branches) ** k for k in range(lat.generations))
        choices = blocks * (item + 1)
    small = 4 * (lat.compact_width + 2) * item + 16 * lat.length + 8 * chunk * 3
    return field + choices + small


def bytes_per_sample(model: Model, chunk: int = 256) -> int:
    """Device memory one sample adds to a batch at its peak (the larger of the initial
    state's and a chunk's allocations, with the safety factor; see
    :func:`jaxshear.memory.device_bytes`, which also counts a batch's fixed part)."""
    return math.ceil(memory.DEVICE_SAFETY * max(memory.device_parts(model, chunk).values()))


MIN_COLUMN_WORK = 4096  # sites per device in one column kernel, to amortise its launch


def auto_batch(
    model: Model, samples: int, n_devices: int, chunk: int = 256, memory_budget=None
) -> int:
    """Default samples per batch. Per device, the larger of: as many samples as keep the
    working set (:func:`working_set_bytes`) within ``CACHE_TARGET`` (about twice a core's
    L2: large batches stream the field from memory at every step), and as many as give
    each column kernel ``MIN_COLUMN_WORK`` sites (small ones are dominated by per-kernel
    costs). Measured on 2 devices at N = 256: batches of 16 samples ran at 2.5e9
    cell-updates/s, of 64 at 1.8e9, of 256 at 0.8e9; at N = 512, batches of 16 at
    2.3-2.9e9, of 6 at 0.7e9. With ``memory_budget`` (device bytes, per device), at most
    the largest batch that fits it (:func:`jaxshear.memory.largest_batch`; at least one).
    """
    by_cache = CACHE_TARGET // working_set_bytes(model, chunk)
    by_work = -(-MIN_COLUMN_WORK // model.lattice.compact_width)
    batch = min(samples, max(1, by_cache, by_work) * n_devices)
    if memory_budget is not None:
        fits = memory.largest_batch(model, memory_budget, chunk, n_devices)
        batch = min(batch, max(fits, 1))
    return batch


class Ensemble:
    """A validated ensemble of one lattice size, run batch after batch on the devices.

    :func:`simulate` is ``Ensemble(...).run()`` then ``.result()``. The I/O layer uses the
    hooks of :meth:`run` to checkpoint: :meth:`export_batch` gives a batch's full state as
    plain NumPy arrays and :meth:`import_batch` restores it, possibly for a longer run.
    Arguments as for :func:`simulate`; ``keep_states=False`` frees each batch's final
    state once it is measured (memory then stays that of one batch, whatever the number of
    samples; :meth:`export_batch` and ``result(return_final=True)`` need the states).
    """

    def __init__(
        self,
        lattice="square",
        disorder="site",
        size=None,
        *,
        length=None,
        width=None,
        samples=1,
        steps=0,
        seed=0,
        arithmetic="exact",
        bits=None,
        observables=DEFAULT,
        initial_field=None,
        snapshot_steps=(),
        snapshot_samples=None,
        linear_until=10,
        points_per_decade=10,
        batch_size=None,
        chunk=256,
        first_sample=0,
        devices=None,
        branches=2,
        segments=2,
        initial=None,
        refresh=None,
        objective="min",
        start_row=None,
        end_row=None,
        keep_states=True,
    ):
        self.keep_states = keep_states
        lat = lattice_of(lattice, disorder, size, length, width, branches, segments)
        self.model = model = Model(
            lat,
            Arithmetic(arithmetic, bits),
            tuple(observables),
            initial=family_of(initial, "initial"),
            refresh=family_of(initial if refresh is None else refresh, "refresh"),
            objective=objective,
            start_row=start_row,
            end_row=end_row,
        )
        samples = _check_int("samples", samples, 1)
        self.steps = steps = _check_int("steps", steps, 0)
        if steps > rng.MAX_STEP:
            raise ValueError(f"steps must be <= {rng.MAX_STEP}, got {steps}")
        self.seed = seed = _check_int("seed", seed, 0)
        if seed > rng.MAX_SEED:
            raise ValueError(f"seed must be < 2**63, got {seed}")
        first_sample = _check_int("first_sample", first_sample, 0)
        if first_sample + samples > 2**32:
            raise ValueError(f"sample indices must be < 2**32, got up to {first_sample + samples}")
        self.chunk = _check_int("chunk", chunk, 1)
        devices = tuple(jax.devices() if devices is None else devices)
        if not devices:
            raise ValueError("devices must hold at least one device")
        if batch_size is None:
            batch = auto_batch(model, samples, len(devices), self.chunk)
        else:
            batch = _check_int("batch_size", batch_size, 1)
        # a batch holds a whole number of samples per device (padding repeats a sample);
        # a batch smaller than the device count uses as many devices as it has samples
        batch = min(batch, samples)
        # equal batches (one compiled shape): the same count of batches, evenly filled
        self.batch = batch = -(-samples // -(-samples // batch))
        self.devices = devices[:batch]
        self.grid = time_grid(steps, linear_until, points_per_decade)
        snaps = np.unique(np.asarray(snapshot_steps, dtype=np.int64).reshape(-1))
        if snaps.size and (snaps.min() < 0 or snaps.max() > steps):
            raise ValueError(f"snapshot_steps must lie in [0, steps={steps}], got {snaps.tolist()}")
        self.snaps = snaps
        self.ids = first_sample + np.arange(samples, dtype=np.int64)
        if snapshot_samples is None:
            snap_ids = self.ids
        else:
            snap_ids = np.asarray(snapshot_samples, dtype=np.int64).reshape(-1)
            missing = np.setdiff1d(snap_ids, self.ids)
            if missing.size:
                raise ValueError(
                    f"snapshot_samples must be among the samples {first_sample}.."
                    f"{first_sample + samples - 1}, got {missing.tolist()}"
                )
        self.snap_ids = np.intersect1d(self.ids, snap_ids) if snaps.size else self.ids[:0]
        self.levels0 = None
        if initial_field is not None:
            self.levels0 = _initial_levels(model, initial_field, samples)
        self.ranges = [(a, min(a + batch, samples)) for a in range(0, samples, batch)]
        self.runs: dict[int, _BatchRun] = {}

    # --- running ----------------------------------------------------------------------
    def run(self, progress=None, after_chunk=None, after_batch=None, stop=None) -> bool:
        """Run every batch to the end; returns False if ``stop()`` asked to stop early.

        progress(n): steps each chunk advanced. after_chunk(i): after each chunk of batch
        i (a checkpoint hook). after_batch(i): when batch i is finished. stop(): polled
        after each chunk; True ends the run at a chunk boundary.
        """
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
        return _kernels(self.model, self.chunk, self.devices)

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
        for name, leaf in zip(dynamics.State._fields, run.state, strict=True):
            if leaf is not None and name != "pyramid":  # the pyramid is derived
                arr = np.asarray(leaf)
                if name == "field":
                    arr = np.moveaxis(arr, field_axis(self.model), 0)
                out[f"state.{name}"] = arr[: run.keep]
        for k, v in run.recorder.rows(run.keep).to_arrays().items():
            out[f"rec.{k}"] = v
        for t, f in run.snapshots.items():
            out[f"snap.{t}"] = f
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
        leaves = {}
        for name in dynamics.State._fields:
            arr = arrays.get(f"state.{name}")
            if arr is None:
                continue
            arr = np.concatenate([arr, np.repeat(arr[-1:], pad, 0)])
            if name == "field":
                arr = np.moveaxis(arr, 0, field_axis(self.model))
            leaves[name] = arr
        kernels = self._kernels()
        with jax.enable_x64(True):
            state = dynamics.State(
                **{
                    name: None if name not in leaves else jax.device_put(leaves[name], sh)
                    for name, sh in zip(
                        dynamics.State._fields, kernels["state_sharding"], strict=True
                    )
                }
            )
            if self.model.lattice.is_hierarchical:
                state = kernels["derive"](state)
        rec = Recorder.from_arrays(
            {k[4:]: v for k, v in arrays.items() if k.startswith("rec.")}, self.model.records
        )
        if not np.array_equal(rec.grid, self.grid):
            rec = rec.regrid(self.grid)
        rec = rec.padded(stop - start + pad)
        full_ids = np.concatenate([ids, np.repeat(ids[-1], pad)])
        run = _BatchRun(self, i, full_ids, stop - start, state, recorder=rec, t=t)
        for key, f in arrays.items():
            if key.startswith("snap."):
                run.snapshots[int(key[5:])] = f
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
        return _assemble(self, runs, return_final)


class _BatchRun:
    """Host time loop of one padded batch of samples (the first ``keep`` are real)."""

    def __init__(self, ens: Ensemble, index, ids, keep, state, recorder=None, t=0):
        self.ens, self.index = ens, index
        self.ids_np = np.asarray(ids)
        self.ids, self.keep, self.state = jnp.asarray(ids), keep, state
        max_record = ens.model.lattice.n_cells * max(ens.model.max_level, ens.model.lattice.width)
        self.recorder = recorder or Recorder(ens.grid, len(ids), ens.model.records, max_record)
        self.t = t
        self.chunk_calls = 0  # compiled chunks run (none for a zero-step run)
        self.snapshots: dict[int, np.ndarray] = {}
        self.final: dict | None = None

    @property
    def finished(self) -> bool:
        return self.final is not None

    def advance(self, stop: int, progress=None) -> None:
        """Run chunks until t == stop."""
        kernels = self.ens._kernels()
        seed = jnp.asarray(self.ens.seed, jnp.int64)
        while self.t < stop:
            n = min(self.ens.chunk, stop - self.t)
            self.state, out = kernels["chunk"](
                self.state, seed, self.ids, jnp.int64(self.t), jnp.int64(n)
            )
            self.recorder.add(self.t, n, {k: np.asarray(v) for k, v in out.items()})
            self.t += n
            self.chunk_calls += 1
            if progress is not None:
                progress(n)

    def take_snapshot(self) -> None:
        rows = np.flatnonzero(np.isin(self.ids_np[: self.keep], self.ens.snap_ids))
        self.snapshots[self.t] = self.fields()[rows]

    def finish(self) -> None:
        """Measure the final field (t = steps) without refreshing it."""
        out = self.ens._kernels()["measure"](self.state)
        self.final = {k: np.asarray(v) for k, v in out.items()}
        if not self.ens.keep_states:
            self.state = None  # its records and snapshots are all that is kept

    def tables(self) -> Recorder:
        """The records including the final measurement (a copy when finished)."""
        if self.final is None:
            return self.recorder
        rec = Recorder.from_arrays(self.recorder.to_arrays(), self.ens.model.records)
        rec.add(self.t, 1, {k: v[:, None] for k, v in self.final.items()})
        return rec

    def fields(self) -> np.ndarray:
        """The stored fields of the batch, sample axis first (B, *internal_shape)."""
        return np.moveaxis(np.asarray(self.state.field), field_axis(self.ens.model), 0)


def _nan_stats(data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error over samples (axis 0) of the recorded (non-NaN) entries;
    with no NaN this is the plain mean and std(ddof=1) / sqrt(n), summed in sample order."""
    count = np.sum(~np.isnan(data), axis=0)
    total = np.sum(np.where(np.isnan(data), 0.0, data), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count
        dev = np.where(np.isnan(data), 0.0, data - mean)
        var = np.sum(dev * dev, axis=0) / (count - 1)
        sem = np.sqrt(var) / np.sqrt(count)
    mean = np.where(count > 0, mean, np.nan)
    sem = np.where(count > 1, sem, np.nan)
    return mean, sem


def _assemble(ens: Ensemble, runs, return_final) -> EnsembleResult:
    model, grid, ids = ens.model, ens.grid, ens.ids
    lat, arith = model.lattice, model.arithmetic
    kw = {
        "grid": model.grid,
        "band_cells": lat.band_cells,
        "off_cells": lat.n_cells - lat.band_cells,
        "length": lat.length,
    }
    lengths = np.diff(grid, prepend=-1)
    n = ids.size
    values = {name: np.full((n, grid.size), np.nan) for name in model.observables}
    window = {name: np.full((n, grid.size), np.nan) for name in model.observables}
    for i, run in enumerate(runs):
        if run is None:
            continue
        start, stop = ens.ranges[i]
        rec = run.tables()
        done = rec.reached
        for name in model.observables:
            record = OBSERVABLES[name].record
            v = to_value(name, rec.value[record][: run.keep][:, done], 1, **kw)
            w = to_value(name, rec.window_sums(record)[: run.keep][:, done], lengths[done], **kw)
            values[name][start:stop, done] = v
            window[name][start:stop, done] = w
    for name in model.observables:
        if OBSERVABLES[name].record in MISSING_AT_ZERO:
            values[name][:, grid == 0] = np.nan
            window[name][:, grid == 0] = np.nan

    def density(stored):
        return lat.to_public(model.values_of(model.decode(np.asarray(stored))))

    snapshots = None
    if ens.snaps.size:
        snapshots = np.full((ens.snap_ids.size, ens.snaps.size, *lat.public_shape), np.nan)
        for run in runs:
            if run is None:
                continue
            mine = np.isin(ens.snap_ids, run.ids_np[: run.keep])
            for j, t in enumerate(ens.snaps.tolist()):
                if t in run.snapshots:
                    snapshots[mine, j] = density(run.snapshots[t])
    final_levels = final_total = None
    if return_final:
        final_levels = np.concatenate(
            [lat.to_public(model.decode(r.fields()[: r.keep]), fill=-1) for r in runs]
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
        "initial": model.initial.to_dict(),
        "refresh": model.refresh.to_dict(),
        "objective": model.objective,
        "start_row": model.start_row,
        "end_row": model.end_row,
        "path_dtype": np.dtype(model.dtype).name,
        "seed": ens.seed,
        "steps": ens.steps,
        "jax_version": jax.__version__,
        "prng_impl": rng.PRNG_IMPL,
        "backend": jax.default_backend(),
        "devices": len(ens.devices),
        "chunk_calls": sum(r.chunk_calls for r in runs if r is not None),
        "step_reached": min((r.t for r in runs if r is not None), default=0)
        if any(r is None or not r.finished for r in runs)
        else ens.steps,
    }
    return EnsembleResult(
        t=grid,
        values=values,
        window=window,
        samples=ids,
        snapshot_t=ens.snaps,
        snapshot_samples=ens.snap_ids,
        snapshots=snapshots,
        info=info,
        final_levels=final_levels,
        final_total=final_total,
    )


@dataclasses.dataclass(frozen=True)
class GroundStates:
    """Ground states of independent fields: energy (S,) float64 (the band's summed
    density, exact while it fits float64), displacement (S,) int64 (unwrapped y(L - 1) -
    y(0); zero on the hierarchical lattice), samples (S,), info."""

    energy: np.ndarray
    displacement: np.ndarray
    samples: np.ndarray
    info: dict


def ground_states(
    lattice="square", disorder="site", size=None, *, samples=1, seed=0, **kw
) -> GroundStates:
    """The band of many independent random fields, without dynamics (a zero-step run:
    one forward sweep and backtrack per sample). Keyword arguments as for
    :func:`simulate` (length, width, initial, objective, start_row, end_row, arithmetic,
    bits, batch_size, devices, ...); statics for, e.g., directed-polymer theory."""
    hier = lattice == "hierarchical"
    obs = ("band_density",) if hier else ("band_density", "band_displacement")
    ens = Ensemble(
        lattice,
        disorder,
        size,
        samples=samples,
        steps=0,
        seed=seed,
        observables=obs,
        keep_states=False,
        **kw,
    )
    ens.run()
    model = ens.model
    k, c2 = model.grid
    n = model.lattice.band_cells
    sums, disp = [], []
    for i in range(len(ens.ranges)):
        run = ens.runs[i]
        rec = run.tables()
        sums.append(rec.value["band_sum"][: run.keep, 0])
        if not hier:
            disp.append(rec.value["displacement"][: run.keep, 0])
    level_sums = np.concatenate(sums)
    energy = np.array([(2 * int(s) + c2 * n) / 2 ** (k + 1) for s in level_sums])
    displacement = (
        np.concatenate(disp).astype(np.int64) if disp else np.zeros(level_sums.size, np.int64)
    )
    return GroundStates(
        energy=energy, displacement=displacement, samples=ens.ids, info=ens.result().info
    )
