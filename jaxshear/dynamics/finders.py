"""A sample's state and how a lattice finds its band: the transfer-matrix sweep (square
and tilted lattices), the hierarchical recursion, and their Gibbs draws at T > 0.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxshear.bands import hierarchical, thermal, transfer
from jaxshear.core import cells, rng
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics.model import Model


class State(NamedTuple):
    """State of one sample.

    field: internal-layout densities in ``model.dtype`` (levels m in exact mode).
    carry: the leaves the observables' carries need, by name (none if they need none):
    ``total``, the int64 sum of the levels m over every cell (for ``mean_density``);
    ``prev_j`` (L,) int32 and ``prev_k`` (L - 1,) int8, the previous band (for
    ``hamming_distance`` and ``band_jump``).
    pyramid: the hierarchical lattice's block costs and choices (derived from the field,
    kept up to date incrementally; see :mod:`jaxshear.bands.hierarchical`), else None.
    """

    field: jax.Array
    carry: dict
    pyramid: hierarchical.Pyramid | None = None


def _geometry(lat: Lattice):
    return lat.generations, lat.segments, lat.branches


# --- how a lattice finds its band: one interface, two implementations ------------------
class Sweep:
    """The square and tilted lattices: each step's band comes from the transfer-matrix
    sweep and backtrack of the field (:mod:`jaxshear.bands.transfer`); nothing is derived from
    the field. In a batch the sample axis of the field is axis 1, (L, B, Wc) for sites and
    (L - 1, B, S, Wc) for bonds, so that the column scan of the vmapped per-sample sweep
    slices its input without a transpose."""

    field_axis = 1

    def derive(self, model, state):
        return state

    def find(self, model, state, key=None, t=None):
        band = model.solve(state.field, cells=not model.arithmetic.exact)
        return band, band.cells

    def band_levels(self, model, state, cells, index):
        """The band's levels (float modes) from its cells as the backtrack read them, not
        by a gather of the field: a read of the field beside its in-place refresh made
        XLA copy the whole field twice every step (seen in the compiled chunk)."""
        return model.decode(cells)

    def refresh(self, model, state, found, index, new_levels):
        return state._replace(field=refresh_field(model, state.field, index, new_levels))


class Recursion:
    """The hierarchical lattice: the band comes from the block pyramid (the cost of every
    block, derived from the field, :mod:`jaxshear.bands.hierarchical`), which is updated
    incrementally along the band's blocks after the refresh. Sample axis 0.

    The refreshed bonds and blocks are written one at a time by loops of
    dynamic_update_slice (:func:`jaxshear.core.cells.write`), not by scatters: a
    scatter keeps XLA:CPU from compiling a chunk's loop into one function (small while
    loop hoisting), and where the byte threshold of that hoisting admits the chunk
    (:mod:`jaxshear.core.devices`) a step runs about 2x faster (docs/hierarchical-cost.md)."""

    field_axis = 0

    def derive(self, model, state):
        pyramid = hierarchical.full_recursion(state.field, *_geometry(model.lattice))
        return state._replace(pyramid=pyramid)

    def find(self, model, state, key=None, t=None):
        blocks = hierarchical.band_blocks(state.pyramid, state.field, *_geometry(model.lattice))
        return transfer.Band(j=blocks.rows, k=None, energy=blocks.energy), blocks

    def band_levels(self, model, state, blocks, index):
        """The band's levels (float modes) from the bond tiles the band read, not from the
        field: a read of the field that its refresh does not depend on makes XLA copy the
        whole field every step (seen in the compiled chunk)."""
        s = model.lattice.segments
        tiles = blocks.tiles  # (B, s**(n-1), s, b)
        branch = jnp.repeat(blocks.choice[-1], s, axis=1).reshape(*tiles.shape[:3], 1)
        cells = jnp.take_along_axis(tiles, branch, axis=3)
        return model.decode(cells.reshape(tiles.shape[0], -1))

    def refresh(self, model, state, blocks, index, new_levels):
        new = model.encode(new_levels, state.field.dtype)  # (B, N)
        geometry = _geometry(model.lattice)
        where, values = jax.vmap(lambda bl, v: hierarchical.changes(bl, v, *geometry))(blocks, new)
        samples = jnp.broadcast_to(jnp.arange(where.shape[0])[:, None], where.shape)
        return state._replace(
            field=cells.write(state.field, index, new),
            pyramid=hierarchical.Pyramid(
                costs=cells.write(state.pyramid.costs, (samples, where), values)
            ),
        )


class Gibbs(Sweep):
    """The square and tilted lattices at T > 0: each step's band is drawn from the Gibbs
    measure of the field (:meth:`Model.sample`, with the words of the sample's key and
    the step), everything else as :class:`Sweep`."""

    def find(self, model, state, key=None, t=None):
        if key is None or t is None:
            raise ValueError("the Gibbs band (temperature > 0) needs the sample's key and t")
        band = model.sample(state.field, key, t)
        return band, band.cells


class GibbsRecursion(Recursion):
    """The hierarchical lattice at T > 0: every step computes the free energy of every
    block from the field (the recursion of :func:`jaxshear.bands.hierarchical.full_recursion`
    with the log-sum-exp, on the Gibbs weights' costs, :meth:`Model.thermal_cost`, in the
    model's ``thermal_dtype``), and the band draws each of its blocks' branches from the
    weights of their children's windows on its way down
    (:func:`jaxshear.bands.hierarchical.gibbs_draw`, one uniform per block from the words of the
    sample's key and the step). No pyramid is kept across steps: updated incrementally
    along the band as at T = 0, a block's log-sum-exp recomputed alone rounded differently
    from the same block in the full recursion (float32, 3 of 85 blocks one ulp apart after
    30 steps), and a resumed run derives its state from the field, so the band must depend
    on the field alone, bit for bit. The cost per step is then O(cells), as on the square
    lattice at T > 0, against O(b N) for the exact incremental update at T = 0."""

    def derive(self, model, state):
        empty = jnp.zeros((0,), model.thermal_dtype)  # nothing derived is kept
        return state._replace(pyramid=hierarchical.Pyramid(costs=empty))

    def find(self, model, state, key=None, t=None):
        if key is None or t is None:
            raise ValueError("the Gibbs band (temperature > 0) needs the sample's key and t")
        n, s, b = _geometry(model.lattice)
        temperature = model.temperature
        pyramid = hierarchical.full_recursion(model.thermal_cost(state.field), n, s, b, temperature)
        words = rng.thermal_words(key, t, hierarchical.block_count(n, s))
        u = thermal.uniforms_of(words, model.thermal_dtype)
        draw = hierarchical.gibbs_draw(u, temperature, n, s, model.thermal_cost)
        blocks = hierarchical.band_blocks(pyramid, state.field, n, s, b, draw=draw)
        energy = jnp.sum(hierarchical.band_cells(blocks, s, b).astype(model.dtype))
        log_z = -blocks.energy / jnp.asarray(temperature, blocks.energy.dtype)
        return transfer.Band(j=blocks.rows, k=None, energy=energy, log_z=log_z), blocks

    def refresh(self, model, state, blocks, index, new_levels):
        new = model.encode(new_levels, state.field.dtype)  # (B, N)
        return state._replace(field=cells.write(state.field, index, new))


SWEEP, RECURSION, GIBBS, GIBBS_RECURSION = Sweep(), Recursion(), Gibbs(), GibbsRecursion()


def finder(model: Model) -> Sweep | Recursion | Gibbs | GibbsRecursion:
    """How the model's lattice finds its band (at T > 0: draws it)."""
    if model.lattice.is_hierarchical:
        return GIBBS_RECURSION if model.temperature > 0 else RECURSION
    return GIBBS if model.temperature > 0 else SWEEP


def refresh_field(model: Model, field: jax.Array, index, new_levels) -> jax.Array:
    """Give the band's cells (``index``: one integer array per field axis, all of one
    shape, from :func:`band_index` or a batch's :func:`_batch_index`) their fresh levels
    (without a scatter: :func:`jaxshear.core.cells.write`)."""
    return cells.write(field, index, model.encode(new_levels))
