"""The band of one field, per geometry: each lattice's geometry names its solver
(:attr:`jaxshear.core.lattice.Geometry.solver`), and a solver gives the two band rules'
primitives on one sample's internal-layout cost field: the minimal path (T = 0) and the
Gibbs measure's log Z and a path drawn from it (T > 0). The time step
(:mod:`jaxshear.dynamics.finders`) and the statics (:mod:`jaxshear.ensemble.statics`:
``find_band``, ``partition_function``, ``sample_bands``) call the same primitives; a new
lattice that the sweep solves needs a geometry only.
"""

from __future__ import annotations

import jax.numpy as jnp

from jaxshear.bands import hierarchical, thermal, transfer
from jaxshear.bands.transfer import Band
from jaxshear.core.lattice import Lattice
from jaxshear.core.ties import CHOICE_DTYPE


class Sweep:
    """The square and tilted lattices: the min-plus transfer-matrix sweep over the columns
    and its backtrack (:mod:`jaxshear.bands.transfer`); at T > 0 the forward log-sum-exp
    scan of free energies and a backward sampling (:mod:`jaxshear.bands.thermal`). In a
    batch the sample axis of a field is axis 1, so that the column scan slices its input
    without a transpose."""

    field_axis = 1

    def ground(self, lat: Lattice, cost, start=None, end=None, inf=None, cells=False) -> Band:
        """The minimal path (``cells``: with the path's entries of ``cost``)."""
        return transfer.solve(lat, cost, start, end, inf, cells)

    def log_z(self, lat: Lattice, cost, temperature, start=None, end=None):
        """log Z of exp(-cost / T) summed over the spanning paths."""
        fronts = thermal.free_energy_fronts(lat, cost, temperature, start)
        return thermal.log_partition(fronts, temperature, end)

    def gibbs(self, lat: Lattice, cost, temperature, uniforms, start=None, end=None) -> Band:
        """A path drawn from the Gibbs measure with the ``uniforms`` (:meth:`draws` of
        them), its energy (the sum of ``cost`` along it) and log Z."""
        fronts = thermal.free_energy_fronts(lat, cost, temperature, start)
        band = thermal.sample_band(lat, cost, fronts, temperature, uniforms, end)
        return band._replace(log_z=thermal.log_partition(fronts, temperature, end))

    def draws(self, lat: Lattice) -> int:
        """Uniforms per Gibbs path: one per column."""
        return lat.length


class Recursion:
    """The hierarchical lattice: the exact recursion over its generations, coarse blocks
    first (:mod:`jaxshear.bands.hierarchical`); at T > 0 the same recursion with the
    log-sum-exp and a branch drawn per block on the way down. A band is given by its rows
    (its steps ``k`` are zero). Sample axis 0."""

    field_axis = 0

    @staticmethod
    def geometry(lat: Lattice) -> tuple[int, int, int]:
        return lat.generations, lat.segments, lat.branches

    def ground(self, lat: Lattice, cost, start=None, end=None, inf=None, cells=False) -> Band:
        """The minimal path by the full recursion (``cells``: with its bonds' costs)."""
        n, s, b = self.geometry(lat)
        pyramid = hierarchical.full_recursion(cost, n, s, b)
        blocks = hierarchical.band_blocks(pyramid, cost, n, s, b)
        k = jnp.zeros(lat.length - 1, CHOICE_DTYPE)
        on = hierarchical.band_cells(blocks, s, b) if cells else None
        return Band(j=blocks.rows, k=k, energy=hierarchical.energy(pyramid), cells=on)

    def log_z(self, lat: Lattice, cost, temperature, start=None, end=None):
        n, s, b = self.geometry(lat)
        return -hierarchical.full_recursion(cost, n, s, b, temperature).costs[0] / temperature

    def gibbs_blocks(self, lat: Lattice, field, temperature, uniforms, weights=None):
        """(the drawn band's blocks, log Z): the free energy of every block of
        ``weights(field)`` (``field`` itself without ``weights``), then a branch drawn per
        block from its children's windows; the blocks read ``field``'s bonds."""
        n, s, b = self.geometry(lat)
        cost = field if weights is None else weights(field)
        pyramid = hierarchical.full_recursion(cost, n, s, b, temperature)
        draw = hierarchical.gibbs_draw(uniforms, temperature, n, s, weights)
        blocks = hierarchical.band_blocks(pyramid, field, n, s, b, draw=draw)
        return blocks, -blocks.energy / jnp.asarray(temperature, blocks.energy.dtype)

    def gibbs(self, lat: Lattice, cost, temperature, uniforms, start=None, end=None) -> Band:
        _, s, b = self.geometry(lat)
        blocks, log_z = self.gibbs_blocks(lat, cost, temperature, uniforms)
        energy = jnp.sum(hierarchical.band_cells(blocks, s, b))
        k = jnp.zeros(lat.length - 1, CHOICE_DTYPE)
        return Band(j=blocks.rows, k=k, energy=energy, log_z=log_z)

    def draws(self, lat: Lattice) -> int:
        """Uniforms per Gibbs path: one per block of the band."""
        return hierarchical.block_count(lat.generations, lat.segments)


SOLVERS = {"sweep": Sweep(), "recursion": Recursion()}


def solver(lat: Lattice) -> Sweep | Recursion:
    """The solver the lattice's geometry names."""
    return SOLVERS[lat.geometry.solver]
