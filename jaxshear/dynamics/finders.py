"""A sample's state and how a lattice finds its band: the transfer-matrix sweep (square
and tilted lattices), the hierarchical recursion, and their Gibbs draws at T > 0.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxshear.bands import hierarchical, solvers, thermal, transfer
from jaxshear.core import cells, rng
from jaxshear.core.ties import CHOICE_DTYPE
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


# --- the band rules, composed with a geometry's solver ---------------------------------
# A geometry's part of the time step (what it derives from the field and keeps, how it
# finds the minimal band or draws the Gibbs band with its solver, how the refresh updates
# what it keeps) is one class per solver; the band rule (T = 0: Minimal, T > 0: Gibbs)
# wraps any of them, so lattices and rules do not multiply.
class SweepBands:
    """The square and tilted lattices: each step's band comes from the transfer-matrix
    sweep and backtrack of the field (:class:`jaxshear.bands.solvers.Sweep`), or at T > 0
    is drawn from the Gibbs measure of the field; nothing is derived from the field. In a
    batch the sample axis of the field is axis 1, (L, B, Wc) for sites and (L - 1, B, S,
    Wc) for bonds, so that the column scan of the vmapped per-sample sweep slices its
    input without a transpose."""

    field_axis = solvers.Sweep.field_axis

    def derive(self, model, state, thermal: bool):
        return state

    def minimal(self, model, state):
        band = model.solve(state.field, cells=not model.arithmetic.exact)
        return band, band.cells

    def gibbs(self, model, state, key, t):
        """The Gibbs band of the stored field at step t: the forward scan of free energies
        and a backward sampling with the words of (key, t)
        (:func:`jaxshear.core.rng.thermal_words`). Its ``energy`` and ``cells`` are those
        of the stored numbers (as :meth:`Model.solve` gives them), so every observable
        reads it as it reads the minimal band."""
        lat, field = model.lattice, state.field
        start, end = model.ends
        cost = model.thermal_cost(field)
        u = thermal.uniforms_of(rng.thermal_words(key, t, lat.length), cost.dtype)
        band = solvers.SOLVERS["sweep"].gibbs(lat, cost, model.temperature, u, start, end)
        stored = field[lat.band_index(band.j, band.k)]
        energy = jnp.sum(stored.astype(model.dtype))
        k = band.k.astype(CHOICE_DTYPE)
        drawn = transfer.Band(j=band.j, k=k, energy=energy, cells=stored, log_z=band.log_z)
        return drawn, stored

    def band_levels(self, model, state, cells, index):
        """The band's levels (float modes) from its cells as the backtrack read them, not
        by a gather of the field: a read of the field beside its in-place refresh made
        XLA copy the whole field twice every step (seen in the compiled chunk)."""
        return model.decode(cells)

    def refresh(self, model, state, found, index, new_levels, thermal: bool):
        return state._replace(field=refresh_field(model, state.field, index, new_levels))


class RecursionBands:
    """The hierarchical lattice (:class:`jaxshear.bands.solvers.Recursion`). At T = 0 the
    band comes from the block pyramid (the cost of every block, derived from the field),
    which is updated incrementally along the band's blocks after the refresh. Sample
    axis 0.

    At T > 0 every step computes the free energy of every block from the field (the
    recursion with the log-sum-exp, on the Gibbs weights' costs, :meth:`Model.thermal_cost`,
    in the model's ``thermal_dtype``), and the band draws each of its blocks' branches from
    the weights of their children's windows on its way down (one uniform per block from
    the words of the sample's key and the step). No pyramid is kept across steps then:
    updated incrementally along the band as at T = 0, a block's log-sum-exp recomputed
    alone rounded differently from the same block in the full recursion (float32, 3 of 85
    blocks one ulp apart after 30 steps), and a resumed run derives its state from the
    field, so the band must depend on the field alone, bit for bit. The cost per step is
    then O(cells), as on the square lattice at T > 0, against O(b N) for the exact
    incremental update at T = 0.

    The refreshed bonds and blocks are written one at a time by loops of
    dynamic_update_slice (:func:`jaxshear.core.cells.write`), not by scatters: a scatter
    keeps XLA:CPU from compiling a chunk's loop into one function (small while loop
    hoisting), and where the byte threshold of that hoisting admits the chunk
    (:mod:`jaxshear.core.devices`) a step runs about 2x faster (docs/hierarchical-cost.md)."""

    field_axis = solvers.Recursion.field_axis
    solver = solvers.SOLVERS["recursion"]

    def derive(self, model, state, thermal: bool):
        if thermal:  # nothing derived is kept
            empty = jnp.zeros((0,), model.thermal_dtype)
            return state._replace(pyramid=hierarchical.Pyramid(costs=empty))
        geometry = self.solver.geometry(model.lattice)
        return state._replace(pyramid=hierarchical.full_recursion(state.field, *geometry))

    def minimal(self, model, state):
        geometry = self.solver.geometry(model.lattice)
        blocks = hierarchical.band_blocks(state.pyramid, state.field, *geometry)
        return transfer.Band(j=blocks.rows, k=None, energy=blocks.energy), blocks

    def gibbs(self, model, state, key, t):
        lat = model.lattice
        words = rng.thermal_words(key, t, self.solver.draws(lat))
        u = thermal.uniforms_of(words, model.thermal_dtype)
        blocks, log_z = self.solver.gibbs_blocks(
            lat, state.field, model.temperature, u, weights=model.thermal_cost
        )
        cells_ = hierarchical.band_cells(blocks, lat.segments, lat.branches)
        energy = jnp.sum(cells_.astype(model.dtype))
        return transfer.Band(j=blocks.rows, k=None, energy=energy, log_z=log_z), blocks

    def band_levels(self, model, state, blocks, index):
        """The band's levels (float modes) from the bond tiles the band read, not from the
        field: a read of the field that its refresh does not depend on makes XLA copy the
        whole field every step (seen in the compiled chunk)."""
        s = model.lattice.segments
        tiles = blocks.tiles  # (B, s**(n-1), s, b)
        branch = jnp.repeat(blocks.choice[-1], s, axis=1).reshape(*tiles.shape[:3], 1)
        cells_ = jnp.take_along_axis(tiles, branch, axis=3)
        return model.decode(cells_.reshape(tiles.shape[0], -1))

    def refresh(self, model, state, blocks, index, new_levels, thermal: bool):
        new = model.encode(new_levels, state.field.dtype)  # (B, N)
        field = cells.write(state.field, index, new)
        if thermal:
            return state._replace(field=field)
        geometry = self.solver.geometry(model.lattice)
        where, values = jax.vmap(lambda bl, v: hierarchical.changes(bl, v, *geometry))(blocks, new)
        samples = jnp.broadcast_to(jnp.arange(where.shape[0])[:, None], where.shape)
        costs = cells.write(state.pyramid.costs, (samples, where), values)
        return state._replace(field=field, pyramid=hierarchical.Pyramid(costs=costs))


BANDS = {"sweep": SweepBands(), "recursion": RecursionBands()}


class Minimal:
    """The band rule at T = 0: the minimal path, by the geometry's solver, with what the
    geometry derives from the field kept across steps."""

    thermal = False

    def __init__(self, bands):
        self.bands = bands
        self.field_axis = bands.field_axis

    def derive(self, model, state):
        return self.bands.derive(model, state, self.thermal)

    def find(self, model, state, key=None, t=None):
        return self.bands.minimal(model, state)

    def band_levels(self, model, state, found, index):
        return self.bands.band_levels(model, state, found, index)

    def refresh(self, model, state, found, index, new_levels):
        return self.bands.refresh(model, state, found, index, new_levels, self.thermal)


class Gibbs(Minimal):
    """The band rule at T > 0: each step's band drawn from the Gibbs measure of the field,
    with the words of the sample's key and the step."""

    thermal = True

    def find(self, model, state, key=None, t=None):
        if key is None or t is None:
            raise ValueError("the Gibbs band (temperature > 0) needs the sample's key and t")
        return self.bands.gibbs(model, state, key, t)


@functools.cache
def rule(kind: type, solver: str) -> Minimal:
    """The band rule ``kind`` (Minimal or Gibbs) composed with the solver ``solver``'s
    part of the step (one object per pair)."""
    return kind(BANDS[solver])


SWEEP, RECURSION = rule(Minimal, "sweep"), rule(Minimal, "recursion")
GIBBS, GIBBS_RECURSION = rule(Gibbs, "sweep"), rule(Gibbs, "recursion")


def finder(model: Model) -> Minimal:
    """How the model finds its band: the rule of its temperature (T > 0: drawn) composed
    with its lattice's solver."""
    return rule(Gibbs if model.temperature > 0 else Minimal, model.lattice.geometry.solver)


def refresh_field(model: Model, field: jax.Array, index, new_levels) -> jax.Array:
    """Give the band's cells (``index``: one integer array per field axis, all of one
    shape, from :func:`band_index` or a batch's :func:`_batch_index`) their fresh levels
    (without a scatter: :func:`jaxshear.core.cells.write`)."""
    return cells.write(field, index, model.encode(new_levels))
