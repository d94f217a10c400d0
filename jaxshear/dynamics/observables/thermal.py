"""The observables of the band at finite temperature: its energy above the ground state
and the free energy of the field."""

from __future__ import annotations

import functools
import math
from fractions import Fraction

import jax.numpy as jnp

from jaxshear.dynamics.observables.base import Step


def _ground_sum(step: Step):
    """Level sum of the minimal band (the ground state) of the step's field: the T = 0
    solver (:meth:`jaxshear.dynamics.Model.solve`), run only for the observable that asks
    for it."""
    model = step.model  # the solver of the lattice: the sweep, or the exact recursion of
    ground = model.solve(step.field, cells=not model.arithmetic.exact)  # the whole field
    band_cells = ground.cells
    if model.arithmetic.exact:
        energy = ground.energy.astype(jnp.int64)
        if model.objective == "max":  # the sweep summed max_level - m
            return model.lattice.band_cells * model.max_level - energy
        return energy
    return jnp.sum(model.decode(band_cells))


def _energy_excess(step: Step):
    """The band's level sum above the ground state's (below it when maximising): >= 0,
    0 at T = 0 where the band is the ground state."""
    excess = step.band_sum - _ground_sum(step)
    return excess if step.model.objective == "min" else -excess


def per_band_cell_density(raw: int, count: int, model) -> float:
    """A level difference per band cell as a density (the offset c cancels)."""
    return raw / (count * model.lattice.band_cells * 2 ** model.grid[0])


def log_paths(model) -> float:
    """ln M, M = (starting sites) K**(L - 1): the number of spanning paths from the
    start (all of them with a free start), at most the number that reach a fixed end; on
    the hierarchical lattice b**(1 + s + ... + s**(n-1)), every path."""
    lat = model.lattice
    if lat.is_hierarchical:  # one branch per band block: b**(sum_k s**k) paths
        return sum(lat.segments**k for k in range(lat.generations)) * math.log(lat.branches)
    starts = 1 if model.start_row is not None else lat.compact_width
    return math.log(starts) + (lat.length - 1) * math.log(len(lat.offsets))


def _free_energy_bound(model) -> int:
    """An upper bound of G (levels; see :func:`_free_energy`): the band's cells times the
    top level, plus T ln M (T in level units) with a fixed end."""
    bound = model.lattice.band_cells * model.max_level + 1
    if model.end_row is not None:
        bound += math.ceil(model.temperature * 2 ** model.grid[0] * log_paths(model))
    return bound


def free_energy_bits(model) -> int:
    """The fraction bits s of the free energy's fixed-point record: G 2**s < 2**53, so
    that its resolution is the rounding of float64 at the bound of G."""
    return max(0, 53 - _free_energy_bound(model).bit_length())


@functools.lru_cache(maxsize=64)
def free_energy_form(model) -> tuple[int, Fraction, Fraction, int]:
    """(s, a n, T ln M, sign) of :func:`free_energy_value` (levels; ``a n`` the offset of
    the stored levels' energy from the cost's, for the n cells of a band)."""
    k, c2 = model.grid
    cells_n = model.lattice.band_cells
    if model.objective == "min":
        shift, sign = Fraction(c2 * cells_n, 2), 1
    else:
        shift, sign = -Fraction((2 * model.max_level + c2) * cells_n, 2), -1
    t_ln_m = Fraction(model.temperature * 2.0**k * log_paths(model))
    return free_energy_bits(model), shift, t_ln_m, sign


def _free_energy(step: Step):
    """The free energy's record, G 2**s rounded to an integer, where
    G = -T ln(Z_e / M) >= 0 (T in level units, Z_e the sum of exp(-e / T) over the spanning
    paths, e a path's sum of stored levels: m, or max_level - m when maximising; M: see
    :func:`log_paths`). At T = 0, G is the minimal e, exact; at T > 0 it comes from the
    Gibbs band's log Z (float64 from the mode's log Z, rounded to the grid 2**-s)."""
    model = step.model
    s, shift, _, _ = free_energy_form(model)
    if step.band.log_z is None:  # T = 0: the ground state's stored level sum
        e = step.band_sum
        if model.objective == "max":
            e = model.lattice.band_cells * model.max_level - e
        return e.astype(jnp.int64) * 2**s
    k = model.grid[0]
    t_level = model.temperature * 2.0**k
    log_z = step.band.log_z.astype(jnp.float64)
    g = t_level * (log_paths(model) - log_z) - float(shift)
    top = _free_energy_bound(model) * 2**s
    return jnp.clip(jnp.rint(g * 2.0**s), 0, top).astype(jnp.int64)


def free_energy_value(raw: int, count: int, model) -> float:
    """-T ln Z / L (+T ln Z / L with "max") in density units from the summed G 2**s:
    sign (G + a n - T ln M) / (2**k L), formed in fractions and rounded once."""
    s, shift, t_ln_m, sign = free_energy_form(model)
    mean = Fraction(raw, count * 2**s)
    return float(sign * (mean + shift - t_ln_m) / (2 ** model.grid[0] * model.lattice.length))
