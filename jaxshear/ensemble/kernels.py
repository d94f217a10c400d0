"""The compiled kernels of one model: its batched step run in chunks of steps, the initial
state, restored states and the final measurement, jitted with the samples split over the
devices (``shard_map``). The model and the chunk length are static, so one configuration
compiles a bounded number of functions whatever the run length, the seed or the number of
samples (the number of steps of a chunk is data)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from jaxshear import dynamics
from jaxshear.core import rng
from jaxshear.dynamics import Model

SAMPLES = "samples"  # mesh axis name: samples are split over devices


def _chunk_local(model: Model, chunk: int, state, seed, samples, t0, n):
    """Advance a batch by n <= chunk steps from t0 (n is data). Records: (B, chunk), those
    of the observables computed at the grid points only left out."""
    keys = jax.vmap(lambda s: rng.sample_key(seed, s))(samples)
    points = model.point_records  # not recorded by the time step (the host measures them)
    buffers = {
        name: jnp.zeros((samples.shape[0], chunk, *shape), jnp.int64)
        for name, shape in model.record_shapes.items()
        if name not in points
    }

    def body(i, carry):
        st, buf = carry
        st, rec = dynamics.step_batch(model, st, keys, t0 + i)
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
    axes = dynamics.batch_axes(model, state)
    return jax.vmap(
        lambda st: dynamics.with_pyramid(model, st),
        in_axes=(axes,),
        out_axes=dynamics.batch_axes(model, state._replace(pyramid=0)),
    )(state)


def _relayout(model: Model, state):
    return state._replace(field=jnp.moveaxis(state.field, 0, dynamics.field_axis(model)))


def _measure_local(model: Model, state, seed, samples, t):
    keys = jax.vmap(lambda s: rng.sample_key(seed, s))(samples)
    return jax.vmap(
        lambda st, k: dynamics.measure(model, st, t, k)[2],
        in_axes=(dynamics.batch_axes(model, state), 0),
    )(state, keys)


def _state_specs(model: Model):
    spec = P(SAMPLES)
    with jax.enable_x64(True):
        carry = jax.eval_shape(lambda: dynamics.initial_state(model, 0, 0)).carry
    return dynamics.State(
        field=P(*([None] * dynamics.field_axis(model)), SAMPLES),
        carry=dict.fromkeys(carry, spec),
        pyramid=spec if model.lattice.is_hierarchical else None,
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


def _sharded(mesh, fn, in_specs, out_specs, donate=()):
    return jax.jit(
        jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False),
        donate_argnums=donate,
    )


@functools.cache
def _fixed_kernels(model: Model, devices: tuple) -> dict:
    """The kernels that do not depend on the chunk length (compiled once per model)."""
    mesh = Mesh(np.array(devices), (SAMPLES,))
    st, s, rep = _state_specs(model), P(SAMPLES), P()
    shardings = jax.tree.map(
        lambda spec: NamedSharding(mesh, spec), st, is_leaf=lambda x: isinstance(x, P)
    )
    return {
        "state_sharding": shardings,
        "initial": _sharded(mesh, functools.partial(_initial_local, model), (rep, s), st),
        "from_levels": _sharded(mesh, functools.partial(_from_levels_local, model), (s,), st),
        "measure": _sharded(mesh, functools.partial(_measure_local, model), (st, rep, s, rep), s),
        "derive": _sharded(
            mesh, functools.partial(_derive_local, model), (st._replace(pyramid=None),), st
        ),
    }


@functools.cache
def kernels(model: Model, chunk: int, devices: tuple):
    """The jitted kernels of a model on a set of devices, samples split over them."""
    mesh = Mesh(np.array(devices), (SAMPLES,))
    st, s, rep = _state_specs(model), P(SAMPLES), P()
    chunk_kernel = _sharded(
        mesh,
        functools.partial(_chunk_local, model, chunk),
        (st, rep, s, rep, rep),
        (st, s),
        donate=(0,),
    )
    return {**_fixed_kernels(model, devices), "chunk": chunk_kernel}
