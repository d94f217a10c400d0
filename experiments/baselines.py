"""Baselines for the benchmark: the same dynamics written the way a scientist would in NumPy.

``numpy_step``: one time step of a batch of square-lattice site samples, a loop over
columns vectorized over rows and samples (samples on the last axis), integer levels,
the same tie rule as jaxshear. It is checked against ``jaxshear.find_band`` before it is
timed.
"""

from __future__ import annotations

import numpy as np


def numpy_band(field: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bands of a batch of site fields, shape (L, W, S) -> rows (L, S), energies (S,)."""
    length, width, n = field.shape
    choice = np.empty((length, width, n), dtype=np.int8)
    front = field[0].copy()
    up = np.empty_like(front)
    down = np.empty_like(front)
    for x in range(1, length):
        up[:-1], up[-1] = front[1:], front[0]  # predecessor y + 1 (step -1, k = 0)
        down[1:], down[0] = front[:-1], front[-1]  # predecessor y - 1 (step +1, k = 2)
        # smallest step index among the minima: k = 0 unless strictly beaten
        best = np.minimum(up, front)
        k = (front < up).astype(np.int8)
        beaten = down < best
        k[beaten] = 2
        choice[x] = k
        front = np.minimum(best, down, out=best) + field[x]
    cols = np.arange(n)
    rows = np.empty((length, n), dtype=np.int64)
    rows[-1] = np.argmin(front, axis=0)
    energy = front[rows[-1], cols]
    offsets = np.array([1, 0, -1])
    for x in range(length - 1, 0, -1):
        rows[x - 1] = (rows[x] + offsets[choice[x, rows[x], cols]]) % width
    return rows, energy


def numpy_step(field: np.ndarray, new_levels: np.ndarray) -> np.ndarray:
    """Find the bands of (L, W, S) and refresh them with new_levels (L, S) in place."""
    rows, _ = numpy_band(field)
    length, _, n = field.shape
    field[np.arange(length)[:, None], rows, np.arange(n)[None, :]] = new_levels
    return rows
