"""The time step, defined once for a batch of samples. A step: find the band B_t, record
the requested observables, refresh the cells the refresh rule names (the band's, and a
refresh zone's: :mod:`jaxshear.dynamics.refresh`). State is carried only for what the
observables ask for (their carries in :mod:`jaxshear.dynamics.observables`: the running
total only for mean_density, the previous band only for hamming_distance or band_jump).
Conventions: docs/model.md ("Time and observables"); only what is asked: docs/scenes.md.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from jaxshear.bands import transfer
from jaxshear.core import rng
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics.finders import (
    State,
    SweepBands,
    finder,
)
from jaxshear.dynamics.model import Model
from jaxshear.dynamics.observables import Step


def with_pyramid(model: Model, state: State) -> State:
    """The state with what its lattice derives from the field (the hierarchical pyramid;
    nothing on the square and tilted lattices)."""
    return finder(model).derive(model, state)


def state_from_levels(model: Model, levels: jax.Array) -> State:
    """State of a field given as internal-layout integer levels m."""
    carry = {}
    for c in model.carries:
        carry.update(c.init(model, levels))
    return with_pyramid(model, State(field=model.encode(levels), carry=carry))


@functools.lru_cache(maxsize=256)
def state_shape(model: Model) -> State:
    """The shapes and dtypes of one sample's state (``jax.ShapeDtypeStruct`` leaves:
    the field, the pyramid, every carry's leaves), traced from abstract initial levels:
    nothing is allocated (not even the lattice's index maps), so what a carry holds is
    known from its ``init`` alone."""
    with jax.enable_x64(True):
        levels = jax.ShapeDtypeStruct(model.lattice.internal_shape, jnp.int64)
        return jax.eval_shape(lambda lv: state_from_levels(model, lv), levels)


@functools.lru_cache(maxsize=256)
def carries_reading_levels(model: Model) -> tuple[str, ...]:
    """The carries whose initial leaves are computed from the initial levels (the running
    total sums them), not only shaped like them: traced, nothing allocated."""
    out = []
    with jax.enable_x64(True):
        levels = jax.ShapeDtypeStruct(model.lattice.internal_shape, jnp.int64)
        for c in model.carries:
            closed = jax.make_jaxpr(lambda lv, c=c: c.init(model, lv))(levels)
            levels_var = closed.jaxpr.invars[0]
            used = [v for eqn in closed.jaxpr.eqns for v in eqn.invars]
            if any(v is levels_var for v in [*used, *closed.jaxpr.outvars]):
                out.append(c.name)
    return tuple(out)


def initial_state(model: Model, seed, sample) -> State:
    """State with the random initial field of sample ``sample`` (pure in seed, sample)."""
    lat = model.lattice
    words = rng.initial_words(rng.sample_key(seed, sample), lat.public_shape)
    return state_from_levels(model, lat.to_internal(model.draw(words, "initial")))


def band_index(lat: Lattice, band: transfer.Band) -> tuple[jax.Array, ...]:
    """Internal-layout index of the band's cells: (x, j_x) for sites and for the bonds of
    the hierarchical lattice, (x, k, j_{x+1}) for bond position x."""
    return lat.band_index(band.j, band.k)


def find(model: Model, state: State, key=None, t=None):
    """The band B_t of one sample's state: (band, what the lattice needs to update its
    derived state after the refresh: the block rows on the hierarchical lattice). At
    T > 0 it is drawn with the words of the sample's ``key`` and the step ``t``."""
    return finder(model).find(model, state, key, t)


def band_levels(model: Model, field: jax.Array, index) -> jax.Array:
    """Integer levels (int64) of the cells at ``index`` (exact in every mode)."""
    return model.decode(field[index])


def band_sum_of(model: Model, band: transfer.Band, levels) -> jax.Array:
    """Level sum of the band: from its energy in exact mode, else the sum of its
    ``levels``."""
    if model.arithmetic.exact:
        energy = band.energy.astype(jnp.int64)
        if model.objective == "max":  # the sweep summed max_level - m
            return model.lattice.band_cells * model.max_level - energy
        return energy
    return jnp.sum(levels)


def records_of(
    model: Model, state: State, band: transfer.Band, band_sum, t=None, at_points=True
) -> dict:
    """The per-step records of the requested observables for band B_t of ``state`` at
    step ``t`` (each observable's ``compute``). ``at_points=False``: without the
    observables computed at the recorded grid points only (the time step; the host
    measures them at the grid points, :meth:`jaxshear.ensemble.hostloop._BatchRun.advance`)."""
    step = Step(model, state.carry, band, band_sum, t=t, field=state.field)
    return {
        o.record: jnp.asarray(o.compute(step), jnp.int64)
        for o in model.observables
        if at_points or not o.at_points
    }


def measure(model: Model, state: State, t=None, key=None):
    """Find the band of the state's field (at step ``t``; at T > 0 drawn with the
    sample's ``key``: the band the step at t draws). Returns (band, its level sum,
    records)."""
    lat = model.lattice
    band, _ = find(model, state, key, t)
    levels = None
    if not model.arithmetic.exact:
        levels = band_levels(model, state.field, band_index(lat, band))
    band_sum = band_sum_of(model, band, levels)
    return band, band_sum, records_of(model, state, band, band_sum, t)


def draw(model: Model, key, t) -> jax.Array:
    """Levels m of the fresh draws for the refreshed cells at step t (the band's first:
    :meth:`jaxshear.dynamics.refresh.Zone.words`)."""
    return model.draw(model.zone.words(model.lattice, key, t), "refresh")


def advance(
    model: Model, state: State, band: transfer.Band, band_sum, new_levels, t=None, old_sum=None
) -> State:
    """The state after the refresh at step ``t``, except the field (see
    :func:`refresh_field`): each carry's ``update`` (``new_levels``: the refreshed cells'
    fresh levels; ``old_sum``: their level sum before, the band's ``band_sum`` unless
    the refresh zone is wider than the band; the step's ``field``: the one B_t was found
    in, before the refresh)."""
    step = Step(
        model, state.carry, band, band_sum, new_levels, t, old_sum=old_sum, field=state.field
    )
    carry = {}
    for c in model.carries:
        carry.update(c.update(step))
    return state._replace(carry=carry)


# --- the time step, defined once for a batch of samples -----------------------------
# Every leaf of a batched state has the sample axis first, except the field, whose sample
# axis is the lattice's (SweepBands.field_axis, RecursionBands.field_axis). The refresh is written
# at batch level with explicit sample indices: vmap of a per-sample scatter moved the
# sample axis first and transposed the whole field every step (measured: about 2x slower
# per step at N = 256, 64 samples); it is a loop of one-cell updates (refresh_field).
FIELD_AXIS = SweepBands.field_axis


def field_axis(model: Model) -> int:
    """Sample axis of a batch's field: 1 on the square and tilted lattices, 0 on the
    hierarchical lattice."""
    return finder(model).field_axis


def batch_axes(model: Model, state: State) -> State:
    """vmap axes of a batched state (None for the leaves the model does not carry)."""
    return State(
        field=field_axis(model),
        carry=dict.fromkeys(state.carry, 0),
        pyramid=None if state.pyramid is None else 0,
    )


def _batch_index(index, axis: int):
    """Per-sample band indices, each (B, cells), as an index into the batched field whose
    sample axis is ``axis``."""
    rows = jnp.broadcast_to(jnp.arange(index[0].shape[0])[:, None], index[0].shape)
    return (*index[:axis], rows, *index[axis:])


def step_batch(model: Model, state: State, keys, t) -> tuple[State, dict]:
    """One time step at time t of every sample of a batch (``keys``: one per sample): find
    each sample's band B_t, record the requested observables, refresh B_t's cells. This is
    the one definition of the dynamics, for every lattice; :func:`step` runs it on a batch
    of one."""
    lat, how, zone = model.lattice, finder(model), model.zone
    axes = batch_axes(model, state)
    band, found = jax.vmap(lambda st, k: how.find(model, st, k, t), in_axes=(axes, 0))(state, keys)
    refreshed = jax.vmap(lambda b: zone.index(lat, b))(band)  # the band's cells first
    index = _batch_index(refreshed, how.field_axis)
    new_levels = jax.vmap(lambda k: draw(model, k, t))(keys)  # (B, refreshed cells)
    levels = None  # the old levels of the band's cells: float modes need them (exact mode
    if not model.arithmetic.exact:  # has their sum in the band's energy)
        levels = how.band_levels(model, state, found, index)  # (B, cells)
    band_sum = jax.vmap(lambda b, lv: band_sum_of(model, b, lv))(band, levels)
    old_sum = band_sum  # the refreshed cells' level sum before the refresh
    if zone.width:  # and the zone's cells beside the band
        beside = tuple(i[:, lat.band_cells :] for i in index)
        old_sum = band_sum + jnp.sum(model.decode(state.field[beside]), axis=1)
    records = jax.vmap(
        lambda st, b, s: records_of(model, st, b, s, t, at_points=False), in_axes=(axes, 0, 0)
    )(state, band, band_sum)
    new = jax.vmap(
        lambda st, b, s, lv, o: advance(model, st, b, s, lv, t, o),
        in_axes=(axes, 0, 0, 0, 0),
        out_axes=axes,
    )(state, band, band_sum, new_levels, old_sum)
    written = [c for c in model.carries if c.write is not None]
    if written:  # carries with field-shaped leaves, at the refreshed cells (batch level)
        at = _batch_index(refreshed, 0)
        carry = dict(new.carry)
        for c in written:
            carry.update(c.write(model, carry, at, t, new_levels))
        new = new._replace(carry=carry)
    # the refreshed cells get their fresh levels, and what the lattice derives from the
    # field (the hierarchical pyramid) follows them (at batch level: RecursionBands)
    new = how.refresh(model, new, found, index, new_levels)
    return new, records


def step(model: Model, state: State, key, t) -> tuple[State, dict]:
    """One time step of one sample: :func:`step_batch` on a batch of one."""
    axes = batch_axes(model, state)

    # the axes are a prefix of the state (one axis for the whole hierarchical pyramid)
    def each(f, axes, tree):
        return jax.tree.map(lambda ax, sub: jax.tree.map(lambda leaf: f(leaf, ax), sub), axes, tree)

    batch = each(jnp.expand_dims, axes, state)
    new, records = step_batch(model, batch, jnp.expand_dims(key, 0), t)
    one = each(jnp.squeeze, batch_axes(model, new), new)
    return one, {k: v[0] for k, v in records.items()}
