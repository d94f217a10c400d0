"""The time grid and the host-side recorder that reduces per-step records onto it.

The grid holds every step t = 0..``linear_until``, then ``points_per_decade`` points per
decade, t = round(10**(i / points_per_decade)), and always the last step. For every grid
point t_g the recorder keeps, per sample, the record at t_g and its sum over the window
(t_{g-1}, t_g] (t_{-1} = -1), in exact integers (Python ints where int64 could
overflow), so that values and window averages do not depend on how time was chunked.
"""

from __future__ import annotations

import numpy as np

INT64_SAFE = 2**62


def time_grid(steps: int, linear_until: int = 10, points_per_decade: int = 10) -> np.ndarray:
    """Sorted unique recording steps in [0, steps] (int64), including 0 and ``steps``."""
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 0:
        raise ValueError(f"steps must be a non-negative integer, got {steps!r}")
    if not isinstance(linear_until, int | np.integer) or linear_until < 0:
        raise ValueError(f"linear_until must be a non-negative integer, got {linear_until!r}")
    if not isinstance(points_per_decade, int | np.integer) or points_per_decade < 1:
        raise ValueError(f"points_per_decade must be a positive integer, got {points_per_decade!r}")
    lin = np.arange(min(linear_until, steps) + 1, dtype=np.int64)
    n_dec = np.log10(max(steps, 1)) * points_per_decade
    log = np.rint(10.0 ** (np.arange(int(np.ceil(n_dec)) + 1) / points_per_decade))
    log = log[(log > linear_until) & (log < steps)].astype(np.int64)
    return np.unique(np.concatenate([lin, log, np.array([steps], dtype=np.int64)]))


class Recorder:
    """Per-sample values and window sums of raw records on a time grid.

    ``max_record``: an upper bound of any single record (to pick int64 or Python ints).
    Records named in ``missing_at_zero`` have no value at t = 0 (the Hamming distance).
    """

    def __init__(self, grid, n_samples: int, names, max_record: int, missing_at_zero=("hamming",)):
        self.grid = np.asarray(grid, dtype=np.int64)
        self.names = tuple(names)
        self.max_record = int(max_record)
        self.missing = set(missing_at_zero) & set(self.names)
        g = len(self.grid)
        self.value = {n: np.zeros((n_samples, g), dtype=object) for n in self.names}
        self.window = {n: np.zeros((n_samples, g), dtype=object) for n in self.names}
        self.carry = {n: np.zeros(n_samples, dtype=object) for n in self.names}
        self.next_t = 0

    def add(self, t0: int, n: int, records: dict) -> None:
        """Take the records of steps t0 .. t0 + n - 1 (arrays (n_samples, >= n) of ints)."""
        if t0 != self.next_t:
            raise ValueError(f"records must arrive in order: expected t={self.next_t}, got {t0}")
        self.next_t = t0 + n
        if n == 0:
            return
        lo, hi = np.searchsorted(self.grid, [t0, t0 + n])
        points = self.grid[lo:hi] - t0  # local indices of grid points in this chunk
        dtype = np.int64 if self.max_record * max(n, 1) < INT64_SAFE else object
        for name in self.names:
            arr = np.asarray(records[name])[:, :n].astype(dtype)
            if name in self.missing and t0 == 0 and n:
                arr = arr.copy()
                arr[:, 0] = 0
            cs = np.cumsum(arr, axis=1, dtype=dtype)
            prev = None
            for gi, li in zip(range(lo, hi), points, strict=True):
                seg = cs[:, li] if prev is None else cs[:, li] - cs[:, prev]
                if prev is None:
                    seg = self.carry[name] + seg.astype(object)
                    self.carry[name] = np.zeros_like(self.carry[name])
                self.value[name][:, gi] = arr[:, li].astype(object)
                self.window[name][:, gi] = seg.astype(object)
                prev = li
            tail = cs[:, -1] if prev is None else cs[:, -1] - cs[:, prev]
            self.carry[name] = self.carry[name] + tail.astype(object)

    def window_lengths(self) -> np.ndarray:
        """Steps in each window (t_{g-1}, t_g]."""
        return np.diff(self.grid, prepend=-1)
