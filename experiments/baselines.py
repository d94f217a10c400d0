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


# --- numba: the compiled loop a careful scientist would write (benchmark-only extra) ----
def make_numba_kernels():
    """Build the numba kernels (imported lazily: numba is a benchmark-only dependency).

    Per sample: a loop over columns and rows with a branch-free inner loop, a front with
    ghost cells for the periodic rows, int8 choices, the same tie rule as jaxshear, and
    numba's own random generator for the refresh (levels uniform on [0, 2**bits)).
    Returns (band, run_serial, run_parallel).
    """
    import numba

    @numba.njit(cache=True, fastmath=False, boundscheck=False)
    def band(field, front, nxt, choice, rows):
        length, width = field.shape
        for y in range(width):
            front[y + 1] = field[0, y]
        front[0] = front[width]
        front[width + 1] = front[1]
        for x in range(1, length):
            fx = field[x]
            cx = choice[x]
            for y in range(width):
                up = front[y + 2]  # predecessor y + 1: step -1, k = 0
                mid = front[y + 1]  # predecessor y: step 0, k = 1
                down = front[y]  # predecessor y - 1: step +1, k = 2
                b1 = mid < up
                m1 = mid if b1 else up
                b2 = down < m1
                best = down if b2 else m1
                cx[y] = 2 if b2 else np.int8(b1)
                nxt[y + 1] = best + fx[y]
            nxt[0] = nxt[width]
            nxt[width + 1] = nxt[1]
            front, nxt = nxt, front
        end = 0
        best = front[1]
        for y in range(1, width):
            v = front[y + 1]
            if v < best:
                best = v
                end = y
        rows[length - 1] = end
        for x in range(length - 1, 0, -1):
            k = choice[x, rows[x]]
            r = rows[x] + 1 - k  # offsets (+1, 0, -1)
            if r < 0:
                r += width
            elif r >= width:
                r -= width
            rows[x - 1] = r
        return best

    @numba.njit(cache=True, boundscheck=False)
    def run_sample(field, steps, bits, seed):
        length, width = field.shape
        np.random.seed(seed)  # noqa: NPY002 (numba njit supports this API)
        front = np.empty(width + 2, dtype=field.dtype)
        nxt = np.empty(width + 2, dtype=field.dtype)
        choice = np.empty((length, width), dtype=np.int8)
        rows = np.empty(length, dtype=np.int64)
        top = 1 << bits
        for _ in range(steps):
            band(field, front, nxt, choice, rows)
            for x in range(length):
                field[x, rows[x]] = np.random.randint(0, top)  # noqa: NPY002

    @numba.njit(cache=True)
    def run_serial(fields, steps, bits, seed):
        for s in range(fields.shape[0]):
            run_sample(fields[s], steps, bits, seed + s)

    @numba.njit(cache=True, parallel=True)
    def run_parallel(fields, steps, bits, seed):
        for s in numba.prange(fields.shape[0]):
            run_sample(fields[s], steps, bits, seed + s)

    return band, run_serial, run_parallel
