"""Independent plain-NumPy references, written on the public layouts only.

Nothing here imports the kernels: brute-force enumeration of every directed path, a
transfer-matrix sweep on the public (L, W) layout with explicit validity masks, and the
band-refresh dynamics driven by the same canonical random words.
"""

from __future__ import annotations

import itertools

import numpy as np

STEPS = {"square": (-1, 0, 1), "tilted": (-1, 1)}


def valid_site(lattice: str, x: int, y: int) -> bool:
    return lattice == "square" or (x + y) % 2 == 0


def path_energy(field, lattice, disorder, rows, ks):
    """Left-to-right sum along a path (same order as the sweep, so float ties agree)."""
    total = field.dtype.type(0)
    if disorder == "site":
        for x, y in enumerate(rows):
            total = total + field[x, y]
    else:
        for x, k in enumerate(ks):
            total = total + field[x, rows[x], k]
    return total


def all_paths(lattice, length, width):
    """Every directed path as (rows, step indices), periodic in y."""
    steps = STEPS[lattice]
    for y0 in range(width):
        if not valid_site(lattice, 0, y0):
            continue
        for ks in itertools.product(range(len(steps)), repeat=length - 1):
            rows = [y0]
            for k in ks:
                rows.append((rows[-1] + steps[k]) % width)
            yield tuple(rows), tuple(ks)


def brute_force_band(field, lattice, disorder, objective="min", start=None, end=None):
    """The band by enumeration and the documented total order on paths: minimal energy
    (maximal with objective "max"), then smallest end row, then step indices read
    backwards; only paths from row ``start`` / to row ``end`` when given."""
    field = np.asarray(field)
    if disorder == "site":
        length, width = field.shape
    else:
        length, width = field.shape[0] + 1, field.shape[1]
    best_key, best = None, None
    for rows, ks in all_paths(lattice, length, width):
        if (start is not None and rows[0] != start) or (end is not None and rows[-1] != end):
            continue
        e = path_energy(field, lattice, disorder, rows, ks)
        key = (-e if objective == "max" else e, rows[-1], tuple(reversed(ks)))
        if best_key is None or key < best_key:
            best_key, best = key, (rows, ks, e)
    rows, ks, e = best
    return np.array(rows), np.array(ks), e


def sweep_band(field, lattice, disorder):
    """Transfer-matrix band on the public layout, with invalid sites at +inf."""
    field = np.asarray(field)
    dtype = field.dtype if np.issubdtype(field.dtype, np.floating) else np.float64
    steps = STEPS[lattice]
    if disorder == "site":
        length, width = field.shape
    else:
        length, width = field.shape[0] + 1, field.shape[1]
    y = np.arange(width)
    valid = np.array([[valid_site(lattice, x, yy) for yy in y] for x in range(length)])
    inf = np.asarray(np.inf, dtype)
    front = np.where(valid[0], field[0] if disorder == "site" else 0, inf).astype(dtype)
    choices = np.zeros((length, width), dtype=np.int64)
    for x in range(1, length):
        best = np.full(width, inf, dtype)
        choice = np.zeros(width, dtype=np.int64)
        for k, s in enumerate(steps):
            pred = (y - s) % width
            cand = front[pred]
            if disorder == "bond":
                cand = cand + field[x - 1, pred, k]
            better = cand < best
            best = np.where(better, cand, best)
            choice = np.where(better, k, choice)
        if disorder == "site":
            best = best + field[x]
        front = np.where(valid[x], best, inf)
        choices[x] = choice
    end = int(np.argmin(front))  # first minimum: smallest row
    rows = [end]
    ks = []
    for x in range(length - 1, 0, -1):
        k = choices[x, rows[-1]]
        ks.append(k)
        rows.append((rows[-1] - steps[k]) % width)
    return np.array(rows[::-1]), np.array(ks[::-1]), front[end]


def band_cells(lattice, disorder, rows, ks):
    """Index tuples of the band's cells in the public layout."""
    if disorder == "site":
        return (np.arange(len(rows)), np.asarray(rows))
    return (np.arange(len(ks)), np.asarray(rows[:-1]), np.asarray(ks))


def zone_offsets(width):
    """The refresh zone's offsets beside the band, in order: -1, +1, -2, +2, ..."""
    return [s * d for d in range(1, width + 1) for s in (-1, 1)]


def zone_cells(lattice, rows, width, zone):
    """Index tuples of the refresh zone's cells beside a band of sites (public layout),
    offset by offset: rows y + d on the square lattice, y + 2d on the tilted one (the
    column's own sites), periodic in y."""
    step = 2 if lattice == "tilted" else 1
    x = np.arange(len(rows))
    return [(x, (np.asarray(rows) + step * d) % width) for d in zone_offsets(zone)]


class Dynamics:
    """Band-refresh dynamics on integer densities m (value (2m + 1) / 2**(bits + 1)); with
    ``zone`` w > 0 (sites only) the w sites on either side of the band's site in each
    column are refreshed too."""

    def __init__(self, m_field, lattice, disorder, bits, zone=0):
        self.m = np.array(m_field, dtype=np.int64)
        self.lattice, self.disorder, self.bits = lattice, disorder, bits
        self.zone = zone
        self.refreshed = None  # the cells refreshed by the last step
        self.valid = self._valid_mask()
        self.prev = None

    def _valid_mask(self):
        shape = self.m.shape  # (L, W) for sites, (L - 1, W, S) for bonds: sources x, y
        length, width = shape[0], shape[1]
        mask = np.array(
            [[valid_site(self.lattice, x, y) for y in range(width)] for x in range(length)]
        )
        return mask if self.disorder == "site" else np.repeat(mask[:, :, None], shape[2], 2)

    def step(self, words=None):
        """Find the band; return (band m-sum, off-band m-sum, hamming); refresh if words
        (the band's words, or with a zone a list: the band's, then one per offset)."""
        field = np.where(self.valid, self.m, 0)
        rows, ks, _e = sweep_band(field, self.lattice, self.disorder)
        cells = band_cells(self.lattice, self.disorder, rows, ks)
        band_sum = int(self.m[cells].sum())
        off_sum = int(field.sum()) - band_sum
        ident = list(rows) if self.disorder == "site" else list(zip(rows[1:], ks, strict=True))
        hamming = jump = None
        if self.prev is not None:
            hamming = sum(a != b for a, b in zip(ident, self.prev, strict=True))
            width = self.m.shape[1]
            jump = sum(
                min((a - b) % width, (b - a) % width)
                for a, b in zip(rows, self.prev_rows, strict=True)
            ) / len(rows)
        self.prev, self.prev_rows = ident, list(rows)
        if words is not None:
            shift = np.uint64(32 - self.bits)
            if not self.zone:
                words = [words]
            todo = [cells, *zone_cells(self.lattice, rows, self.m.shape[1], self.zone)]
            for where, w in zip(todo, words, strict=True):
                self.m[where] = np.asarray(w, dtype=np.uint64) >> shift
            self.refreshed = todo
        return band_sum, off_sum, hamming, jump


# --- the hierarchical (diamond) lattice ---------------------------------------------------
def hierarchical_paths(n, s, b):
    """Every spanning path of generation n as (rows, choices): a branch per block, the
    coarse block first, then its segments' blocks in order (depth first)."""

    def rec(k, y):
        if k == n:
            yield [y], ()
            return
        for beta in range(b):
            subs = [list(rec(k + 1, y * b + beta)) for _ in range(s)]
            for combo in itertools.product(*subs):
                yield (
                    [r for part, _ in combo for r in part],
                    (beta, *(c for _, cs in combo for c in cs)),
                )

    return list(rec(0, 0))


def hierarchical_band(field, n, s, b):
    """Brute force: minimal energy, then the smallest choices in that order."""
    best = None
    for rows, choices in hierarchical_paths(n, s, b):
        key = (sum(field[x, y] for x, y in enumerate(rows)), choices)
        if best is None or key < best[0]:
            best = (key, rows)
    return np.array(best[1]), best[0][0]


def hierarchical_band_recursive(field, n, s, b):
    """The band by the plain recursion over generations (NumPy, no incremental update)."""
    costs, choices, level = [None] * n, [None] * n, np.asarray(field)
    for k in range(n - 1, -1, -1):
        xs, yb = level.shape
        sums = level.reshape(xs // s, s, yb // b, b).sum(axis=1)
        choices[k] = np.argmin(sums, axis=-1)  # the first minimum: the smallest branch
        level = np.min(sums, axis=-1)
        costs[k] = level
    rows = np.zeros(1, dtype=np.int64)
    for k in range(n):
        beta = choices[k][np.arange(s**k), rows]
        rows = np.repeat(rows * b + beta, s)
    return rows, costs[0][0, 0]
