"""The built-in records of one step (Hamming distance, jumps, displacement, hash,
overlap) and the values formed from their sums."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear.dynamics.observables.base import Dim, Step
from jaxshear.dynamics.observables.carries import _waiting_bands


# --- the built-in records and values ---------------------------------------------------
def _hamming(step: Step):
    band, carry = step.band, step.carry
    differs = band.j != carry["prev_j"]
    if "prev_k" in carry:
        differs = differs[1:] | (band.k != carry["prev_k"])
    return jnp.sum(differs, dtype=jnp.int64)


JUMP_FRACTION = (1, 2)  # a jump: B_t differs from B_{t-1} at more than 1/2 of its positions


def _is_jump(step: Step):
    """1 if B_t differs from B_{t-1} at more than half of the band's positions (the
    Hamming distance's positions), else 0."""
    a, b = JUMP_FRACTION
    return (b * _hamming(step) > a * step.lattice.positions).astype(jnp.int64)


def _jump(step: Step):
    lat = step.lattice
    x = jnp.arange(lat.length)
    dy = (lat.rows(x, step.band.j) - lat.rows(x, step.carry["prev_j"])) % lat.width
    return jnp.sum(jnp.minimum(dy, lat.width - dy), dtype=jnp.int64)


def _displacement(step: Step):
    steps = jnp.asarray(step.lattice.steps, jnp.int64)
    return jnp.sum(steps[step.band.k.astype(jnp.int32)])


HASH_PRIME = 2**31 - 1
HASH_BASE = 16807


def band_hash(lat, band) -> jax.Array:
    """sum over positions x of (c_x + 1) * 16807**x mod 2**31 - 1 (int64), where c_x is
    the band's cell at x: its compact site for sites, site and step for bonds, the bond's
    row in column x on the hierarchical lattice (a band is given by its rows there)."""
    if lat.has_bond_steps:
        cells = band.j[1:].astype(jnp.int64) * lat.n_steps + band.k.astype(jnp.int64)
    else:
        cells = band.j.astype(jnp.int64)
    powers = [1]
    for _ in range(cells.shape[0] - 1):
        powers.append(powers[-1] * HASH_BASE % HASH_PRIME)
    terms = (cells + 1) * jnp.asarray(powers, jnp.int64) % HASH_PRIME
    return jnp.sum(terms) % HASH_PRIME


def _overlap(step: Step):
    """Per waiting time, the positions where B_t and B_{t_w} coincide (the positions of
    the Hamming distance: columns for sites, bond positions for bonds)."""
    j, k = _waiting_bands(step)
    same = step.band.j[None, :] == j
    if k is not None:
        same = same[:, 1:] & (step.band.k[None, :] == k)
    return jnp.sum(same, axis=1, dtype=jnp.int64)


def _waiting_dims(model) -> tuple[Dim, ...]:
    return (
        Dim(
            "waiting_time",
            tuple(range(len(model.waiting_times))),
            "index of the waiting time t_w (waiting_time_steps: t_w in steps, per size)",
        ),
    )


def _from_waiting_times(model) -> np.ndarray:
    """The first step of each entry of a two-time observable: its waiting time."""
    return np.asarray(model.waiting_times, np.int64)


def per_cell(raw: int, count: int, model) -> float:
    """The mean fraction of the lattice's cells."""
    return raw / (count * model.lattice.n_cells)


def not_per_cell(raw: int, count: int, model) -> float:
    """1 minus the mean fraction of the lattice's cells."""
    n = model.lattice.n_cells
    return (count * n - raw) / (count * n)


def per_position(raw: int, count: int, model) -> float:
    """The mean fraction of the band's positions (columns for sites, bond positions for
    bonds)."""
    return raw / (count * model.lattice.positions)


def per_step(raw: int, count: int, model) -> float:
    """The plain mean over the steps."""
    return raw / count


def per_step_and_column(raw: int, count: int, model) -> float:
    return raw / (count * model.lattice.length)


def density_of(cells: str) -> Callable:
    """The mean density of the ``cells`` ("off_cells" or "band_cells") from their level
    sum: a level m stands for (m + c) / 2**k, so n cells of level sum S have the mean
    density (2 S + 2c n) / (2**(k + 1) n)."""

    def value(raw: int, count: int, model) -> float:
        k, c2 = model.grid
        lat = model.lattice
        n = lat.band_cells if cells == "band_cells" else lat.n_cells - lat.band_cells
        return (2 * raw + c2 * n * count) / (2 ** (k + 1) * n * count)

    return value


def _sign(objective: str) -> float:
    return 1.0 if objective == "min" else -1.0


def _limit(law, objective, bits):
    lo, hi = law.bounds()
    return (hi if objective == "min" else lo), _sign(objective)


def _law_mean(law, objective, bits):
    return law.mean(bits), _sign(objective)
