"""The time grid (:func:`time_grid`) and the host-side recorder that reduces per-step
records onto it (per sample and grid point, the record and its cumulative sum in exact
integers, so that values and window averages do not depend on chunking, interruption or
resumption, and a finished run extends exactly on a longer grid). The grid and the window
averages: docs/model.md ("Time grid").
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
    ppd = int(points_per_decade)
    n_log = int(np.ceil(np.log10(max(steps, 1)) * ppd)) + 1  # candidates 10**(i / ppd)
    # Below x* = 1 / (10**(1/ppd) - 1) successive candidates lie less than 1 apart, so
    # their rounded values take every integer from 1 up: the candidates below index i0
    # (whose values stay below x* / 2) are the integers 1..rint(10**(i0 / ppd)), formed
    # without listing them; only those from i0 on are computed (a dense grid of a huge
    # points_per_decade costs the steps it can hold, not its candidates).
    xstar = 1.0 / np.expm1(np.log(10.0) / ppd)
    i0 = int(np.floor(ppd * np.log10(xstar / 2))) if xstar > 2 else 0
    i0 = min(max(i0, 0), n_log - 1)
    log = np.rint(10.0 ** (np.arange(i0, n_log, dtype=np.int64) / ppd))
    top = min(int(np.rint(10.0 ** (i0 / ppd))), steps - 1)
    dense = np.arange(max(linear_until + 1, 1), top + 1, dtype=np.int64)
    low = max(linear_until, top)  # lin and dense hold every step up to here
    log = np.unique(log[(log > low) & (log < steps)]).astype(np.int64)
    last = np.array([steps] if steps > low else [], dtype=np.int64)
    return np.concatenate([lin, dense, log, last])  # sorted, disjoint pieces


def _to_words(a: np.ndarray) -> np.ndarray:
    """Non-negative Python ints (object array) -> int64 array (..., 2) of 62-bit words."""
    flat = [int(v) for v in a.reshape(-1)]
    out = np.array([[v >> 62, v & (INT64_SAFE - 1)] for v in flat], dtype=np.int64)
    return out.reshape((*a.shape, 2))


def _from_words(w: np.ndarray) -> np.ndarray:
    hi, lo = w[..., 0].reshape(-1), w[..., 1].reshape(-1)
    out = np.array([(int(h) << 62) | int(v) for h, v in zip(hi, lo, strict=True)], dtype=object)
    return out.reshape(w.shape[:-1])


class Recorder:
    """Per-sample values and cumulative sums of raw records on a time grid.

    ``shapes``: record name -> the extra dimensions of its entry per step (() for a
    number; a sequence of names means numbers). ``max_record``: an upper bound of any
    single record (to pick int64 or Python ints). Records named in ``missing_at_zero``
    have no value at t = 0 (the Hamming distance); they count as 0 in the sums.
    ``next_t``: the first step not yet recorded. Arrays: value[name] and
    cumulative[name] (samples, points, *shape), running[name] (samples, *shape).
    """

    def __init__(self, grid, n_samples: int, shapes, max_record: int, missing_at_zero=()):
        self.grid = np.asarray(grid, dtype=np.int64)
        if not isinstance(shapes, dict):
            shapes = dict.fromkeys(shapes, ())
        self.shapes = {n: tuple(v) for n, v in shapes.items()}
        self.names = tuple(self.shapes)
        self.n_samples = n_samples
        self.max_record = int(max_record)
        self.missing = tuple(n for n in self.names if n in set(missing_at_zero))
        g = len(self.grid)
        self.value = {n: np.zeros((n_samples, g, *v), dtype=object) for n, v in self.shapes.items()}
        self.cumulative = {
            n: np.zeros((n_samples, g, *v), dtype=object) for n, v in self.shapes.items()
        }
        self.running = {n: np.zeros((n_samples, *v), dtype=object) for n, v in self.shapes.items()}
        self.next_t = 0

    def add(self, t0: int, n: int, records: dict, at: dict | None = None) -> None:
        """Take the records of steps t0 .. t0 + n - 1 (arrays (n_samples, >= n) of ints).
        ``at``: records measured at step t0 only (arrays (n_samples, *shape)), zero at the
        other steps: those of the observables computed at the grid points only, which the
        time step does not record (a chunk that holds a grid point starts at it)."""
        if t0 != self.next_t:
            raise ValueError(f"records must arrive in order: expected t={self.next_t}, got {t0}")
        self.next_t = t0 + n
        if n == 0:
            return
        at = at or {}
        lo, hi = np.searchsorted(self.grid, [t0, t0 + n])
        points = self.grid[lo:hi] - t0  # local indices of grid points in this chunk
        dtype = np.int64 if self.max_record * max(n, 1) < INT64_SAFE else object
        for name in self.names:
            if name not in records:  # zero but at t0
                first = np.asarray(at[name]) if name in at else None
                if first is not None and name in self.missing and t0 == 0:
                    first = np.zeros_like(first)
                base = self.running[name]
                if first is not None:
                    base = base + first.astype(object)
                if points.size:
                    self.value[name][:, lo:hi] = 0
                    if first is not None and points[0] == 0:
                        self.value[name][:, lo] = first.astype(object)
                    self.cumulative[name][:, lo:hi] = base[:, None]
                self.running[name] = base
                continue
            arr = np.asarray(records[name])[:, :n].astype(dtype)
            if name in self.missing and t0 == 0:
                arr = arr.copy()
                arr[:, 0] = 0
            cs = np.cumsum(arr, axis=1, dtype=dtype)
            base = self.running[name]
            if points.size:
                self.value[name][:, lo:hi] = arr[:, points].astype(object)
                self.cumulative[name][:, lo:hi] = base[:, None] + cs[:, points].astype(object)
            self.running[name] = base + cs[:, -1].astype(object)

    def empty_like(self, grid=None, n_samples=None) -> Recorder:
        """A recorder of the same records with nothing recorded."""
        return Recorder(
            self.grid if grid is None else grid,
            self.n_samples if n_samples is None else n_samples,
            self.shapes,
            self.max_record,
            self.missing,
        )

    @property
    def reached(self) -> np.ndarray:
        """Boolean (G,): grid points already recorded."""
        return self.grid < self.next_t

    def window_sums(self, name: str) -> np.ndarray:
        """Sums of the record over each window (t_{g-1}, t_g] (object array (S, G))."""
        c = self.cumulative[name]
        prev = np.concatenate([np.zeros_like(c[:, :1]), c[:, :-1]], axis=1)
        return c - prev

    def window_lengths(self) -> np.ndarray:
        """Steps in each window (t_{g-1}, t_g]."""
        return np.diff(self.grid, prepend=-1)

    # --- saving, restoring and changing the grid ------------------------------------
    def to_arrays(self) -> dict:
        """Plain NumPy arrays (no pickling) that :meth:`from_arrays` restores exactly."""
        out = {
            "grid": self.grid,
            "next_t": np.int64(self.next_t),
            "n_samples": np.int64(self.n_samples),
            "max_record": np.array(self.max_record, dtype=object).astype(str),
        }
        for name in self.names:
            out[f"value.{name}"] = _to_words(self.value[name])
            out[f"cumulative.{name}"] = _to_words(self.cumulative[name])
            out[f"running.{name}"] = _to_words(self.running[name])
        return out

    @classmethod
    def from_arrays(cls, arrays: dict, shapes, missing_at_zero=()) -> Recorder:
        grid = np.asarray(arrays["grid"], dtype=np.int64)
        rec = cls(
            grid,
            int(arrays["n_samples"]),
            shapes,
            int(str(arrays["max_record"])),
            missing_at_zero,
        )
        rec.next_t = int(arrays["next_t"])
        for name in rec.names:
            rec.value[name] = _from_words(arrays[f"value.{name}"])
            rec.cumulative[name] = _from_words(arrays[f"cumulative.{name}"])
            rec.running[name] = _from_words(arrays[f"running.{name}"])
        return rec

    def regrid(self, grid) -> Recorder:
        """The same records on another grid (a longer run's): every point of the new grid
        already reached must be a point of this grid."""
        grid = np.asarray(grid, dtype=np.int64)
        done = grid[grid < self.next_t]
        missing = np.setdiff1d(done, self.grid)
        if missing.size:
            raise ValueError(f"cannot regrid: steps {missing.tolist()} were not recorded")
        new = self.empty_like(grid=grid)
        new.next_t = self.next_t
        src = np.searchsorted(self.grid, done)
        for name in self.names:
            new.value[name][:, : done.size] = self.value[name][:, src]
            new.cumulative[name][:, : done.size] = self.cumulative[name][:, src]
            new.running[name] = self.running[name].copy()
        return new

    def rows(self, n: int) -> Recorder:
        """The records of the first n samples."""
        return self._with_rows(lambda a: a[:n], n)

    def padded(self, n: int) -> Recorder:
        """The records with the last sample repeated up to n samples."""
        extra = n - self.n_samples
        return self._with_rows(lambda a: np.concatenate([a, np.repeat(a[-1:], extra, 0)]), n)

    def _with_rows(self, f, n: int) -> Recorder:
        new = self.empty_like(n_samples=n)
        new.next_t = self.next_t
        for name in self.names:
            new.value[name] = f(self.value[name])
            new.cumulative[name] = f(self.cumulative[name])
            new.running[name] = f(self.running[name])
        return new
