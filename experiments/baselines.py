"""Baselines for the benchmark: the same dynamics written the way a scientist would, in
NumPy and in numba, for the square and tilted lattices with site and bond disorder.

One step: find the band (free ends, the tie rule of docs/model.md: the smallest end row,
then at every site the smallest step index among the minimal predecessors), then refresh
its cells (its L sites, or the L - 1 bonds it uses) with fresh integer levels. Both are
checked against ``jaxshear.find_band`` (``check_baseline``) before they are timed.

Layouts (x first; NumPy batches put the samples on a last axis, numba batches on a first):

- square, site: (L, W), entry [x, y];
- tilted, site: (L, W / 2), entry [x, i] is the site (x, y) with y = x % 2 + 2 i (the
  lattice's sites of column x in increasing row);
- bond: (L - 1, S, Wc), each bond stored with the site it enters: entry [x, k, j] is the
  bond by which step k enters site j of column x + 1 (S = 3 steps s = (-1, 0, +1) on the
  square lattice, S = 2 steps s = (-1, +1) on the tilted one; Wc = W or W / 2).

``baseline_layout`` makes them from the public layouts of docs/model.md (a bond [x, y, k]
there joins (x, y) to (x + 1, (y + s_k) mod W)). The predecessor of site j of column x
through step k is site j + 1 - k of column x - 1 on the square lattice, j + x % 2 - k on
the tilted one (mod Wc), and the end row order is the order of j. Band rows come back in
these indices (``public_rows`` gives the rows y).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

VARIANTS = (("square", "site"), ("square", "bond"), ("tilted", "site"), ("tilted", "bond"))
STEPS = {"square": (-1, 0, 1), "tilted": (-1, 1)}


def _sites(x: int, width: int, lattice: str) -> np.ndarray:
    """Rows y of the sites of column x, in baseline order."""
    return np.arange(width) if lattice == "square" else x % 2 + np.arange(0, width, 2)


def baseline_layout(public: np.ndarray, lattice: str, disorder: str) -> np.ndarray:
    """The baseline layout of a public field (x on axis 0, y on axis 1, then the bond
    step for bonds, then any trailing axes, e.g. samples)."""
    length, width = public.shape[:2]
    steps = STEPS[lattice]
    if disorder == "site":
        return np.stack([public[x, _sites(x, width, lattice)] for x in range(length)])
    # the bond into site y of column x + 1 by step s leaves site y - s of column x
    into = [
        [public[x, (_sites(x + 1, width, lattice) - s) % width, k] for k, s in enumerate(steps)]
        for x in range(length)
    ]
    return np.array(into)


def public_rows(rows: np.ndarray, lattice: str) -> np.ndarray:
    """Rows y of band rows in baseline indices, shape (L, ...)."""
    if lattice == "square":
        return rows
    x = np.arange(rows.shape[0]).reshape((-1,) + (1,) * (rows.ndim - 1))
    return x % 2 + 2 * rows


def field_shape(lattice: str, disorder: str, n: int) -> tuple[int, ...]:
    """Baseline shape of one sample of size N (L = W = N)."""
    wc = n if lattice == "square" else n // 2
    return (n - 1, len(STEPS[lattice]), wc) if disorder == "bond" else (n, wc)


# --- NumPy: a loop over columns, vectorized over rows and samples -----------------------
def _roll_up(a, out):
    """out[i] = a[(i + 1) mod n] along axis 0."""
    out[:-1], out[-1] = a[1:], a[0]
    return out


def _roll_down(a, out):
    """out[i] = a[(i - 1) mod n] along axis 0."""
    out[1:], out[0] = a[:-1], a[-1]
    return out


def _first_min(c0, c1, c2=None):
    """Minimum of the candidates and the index of the first one attaining it (int8)."""
    best = np.minimum(c0, c1)
    k = (c1 < c0).astype(np.int8)
    if c2 is not None:
        # k is 0 or 1: 2 where c2 is smaller (a masked store, k[c2 < best] = 2, made the
        # square-lattice NumPy sweep about 3.4 times slower at N = 256, 64 samples)
        k = np.maximum(k, np.int8(2) * (c2 < best))
        np.minimum(best, c2, out=best)
    return best, k


def _ends(front):
    cols = np.arange(front.shape[1])
    end = np.argmin(front, axis=0)  # the first minimum: the smallest end row
    return end, front[end, cols], cols


def numpy_square_site(field):
    length, width, n = field.shape
    choice = np.empty((length, width, n), dtype=np.int8)
    front = field[0].copy()
    up, down = np.empty_like(front), np.empty_like(front)
    for x in range(1, length):
        _roll_up(front, up)  # predecessor y + 1: step -1, k = 0
        _roll_down(front, down)  # predecessor y - 1: step +1, k = 2
        front, choice[x] = _first_min(up, front, down)
        front += field[x]
    rows = np.empty((length, n), dtype=np.int64)
    ks = np.empty((length - 1, n), dtype=np.int8)
    rows[-1], energy, cols = _ends(front)
    for x in range(length - 1, 0, -1):
        ks[x - 1] = choice[x, rows[x], cols]
        rows[x - 1] = (rows[x] + 1 - ks[x - 1]) % width
    return rows, ks, energy


def numpy_square_bond(bonds):
    n_bonds, _, width, n = bonds.shape
    choice = np.empty((n_bonds, width, n), dtype=np.int8)
    front = np.zeros((width, n), dtype=bonds.dtype)
    up, down = np.empty_like(front), np.empty_like(front)
    for x in range(n_bonds):
        bx = bonds[x]
        _roll_up(front, up)  # from y + 1 by step -1, k = 0
        _roll_down(front, down)  # from y - 1 by step +1, k = 2
        up += bx[0]
        down += bx[2]
        front, choice[x] = _first_min(up, front + bx[1], down)
    rows = np.empty((n_bonds + 1, n), dtype=np.int64)
    ks = np.empty((n_bonds, n), dtype=np.int8)
    rows[-1], energy, cols = _ends(front)
    for x in range(n_bonds - 1, -1, -1):
        ks[x] = choice[x, rows[x + 1], cols]
        rows[x] = (rows[x + 1] + 1 - ks[x]) % width
    return rows, ks, energy


def numpy_tilted_site(field):
    length, wc, n = field.shape
    choice = np.empty((length, wc, n), dtype=np.int8)
    front = field[0].copy()
    other = np.empty_like(front)
    for x in range(1, length):
        if x % 2:  # k = 0 from site i + 1, k = 1 from site i
            front, choice[x] = _first_min(_roll_up(front, other), front)
        else:  # k = 0 from site i, k = 1 from site i - 1
            front, choice[x] = _first_min(front, _roll_down(front, other))
        front += field[x]
    rows = np.empty((length, n), dtype=np.int64)
    ks = np.empty((length - 1, n), dtype=np.int8)
    rows[-1], energy, cols = _ends(front)
    for x in range(length - 1, 0, -1):
        ks[x - 1] = choice[x, rows[x], cols]
        rows[x - 1] = (rows[x] + x % 2 - ks[x - 1]) % wc
    return rows, ks, energy


def numpy_tilted_bond(bonds):
    n_bonds, _, wc, n = bonds.shape
    choice = np.empty((n_bonds, wc, n), dtype=np.int8)
    front = np.zeros((wc, n), dtype=bonds.dtype)
    other = np.empty_like(front)
    for x in range(n_bonds):
        bx = bonds[x]
        if (x + 1) % 2:  # into site i of column x + 1: k = 0 from i + 1, k = 1 from i
            _roll_up(front, other)
            other += bx[0]
            front, choice[x] = _first_min(other, front + bx[1])
        else:  # k = 0 from i, k = 1 from i - 1
            _roll_down(front, other)
            other += bx[1]
            front, choice[x] = _first_min(front + bx[0], other)
    rows = np.empty((n_bonds + 1, n), dtype=np.int64)
    ks = np.empty((n_bonds, n), dtype=np.int8)
    rows[-1], energy, cols = _ends(front)
    for x in range(n_bonds - 1, -1, -1):
        ks[x] = choice[x, rows[x + 1], cols]
        rows[x] = (rows[x + 1] + (x + 1) % 2 - ks[x]) % wc
    return rows, ks, energy


NUMPY_BANDS = {
    ("square", "site"): numpy_square_site,
    ("square", "bond"): numpy_square_bond,
    ("tilted", "site"): numpy_tilted_site,
    ("tilted", "bond"): numpy_tilted_bond,
}


def numpy_band(field, lattice="square", disorder="site"):
    """Bands of a batch (baseline layout, samples last): rows (L, S) in baseline
    indices, step indices (L - 1, S) int8, energies (S,)."""
    return NUMPY_BANDS[lattice, disorder](field)


def numpy_step(field, new_levels, lattice="square", disorder="site"):
    """Find the bands of a batch and refresh their cells in place with new_levels (cells
    of a band, S): the sites, or the bonds the band takes. Returns (rows, step indices)."""
    rows, ks, _ = numpy_band(field, lattice, disorder)
    samples = np.arange(field.shape[-1])[None, :]
    if disorder == "bond":
        x = np.arange(ks.shape[0])[:, None]
        field[x, ks, rows[1:], samples] = new_levels
    else:
        field[np.arange(rows.shape[0])[:, None], rows, samples] = new_levels
    return rows, ks


# --- numba: the compiled loop a careful scientist would write (benchmark-only extra) ----
class NumbaKernels(NamedTuple):
    solve: object  # field -> (rows, step indices, energy) of one sample
    run_serial: object  # (fields, steps, bits, seed): samples one after the other
    run_parallel: object  # the same with prange over samples


def make_numba_kernels() -> dict[tuple[str, str], NumbaKernels]:
    """Build the numba kernels of every (lattice, disorder) (imported lazily: numba is a
    benchmark-only dependency; each compiles at its first call).

    Per sample: a loop over columns and rows with a branch-free inner loop, a front with
    ghost cells for the periodic rows (bonds are stored with the site they enter, so that
    a column is one pass over contiguous rows, as for sites), int8 choices, the same tie
    rule as jaxshear, and numba's own random generator for the refresh (levels uniform on
    [0, 2**bits)). A batch of fields has the samples first.
    """
    import numba

    def njit(**kw):
        return numba.njit(cache=True, boundscheck=False, **kw)

    @njit()
    def ghost(a, wc):
        a[0] = a[wc]
        a[wc + 1] = a[1]

    @njit()
    def end_site(front, wc, offset):
        """Index of the first minimum of front[offset : offset + wc] and the minimum."""
        end = 0
        best = front[offset]
        for j in range(1, wc):
            v = front[offset + j]
            if v < best:
                best = v
                end = j
        return end, best

    @njit()
    def wrap(r, wc):
        if r < 0:
            return r + wc
        if r >= wc:
            return r - wc
        return r

    @njit()
    def square_site(field, ext, choice, rows, ks):
        length, width = field.shape
        front, nxt = ext[0], ext[1]
        for y in range(width):
            front[y + 1] = field[0, y]
        ghost(front, width)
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
                cx[y] = 2 if b2 else np.int8(b1)
                nxt[y + 1] = (down if b2 else m1) + fx[y]
            ghost(nxt, width)
            front, nxt = nxt, front
        end, best = end_site(front, width, 1)
        rows[length - 1] = end
        for x in range(length - 1, 0, -1):
            k = choice[x, rows[x]]
            ks[x - 1] = k
            rows[x - 1] = wrap(rows[x] + 1 - k, width)
        return best

    @njit()
    def square_bond(bonds, ext, choice, rows, ks):
        n_bonds, width = bonds.shape[0], bonds.shape[2]
        front, nxt = ext[0], ext[1]
        for y in range(width + 2):
            front[y] = 0
        for x in range(n_bonds):
            b0, b1, b2 = bonds[x, 0], bonds[x, 1], bonds[x, 2]
            cx = choice[x]
            for y in range(width):
                up = front[y + 2] + b0[y]  # from y + 1 by step -1, k = 0
                mid = front[y + 1] + b1[y]  # from y by step 0, k = 1
                down = front[y] + b2[y]  # from y - 1 by step +1, k = 2
                lt = mid < up
                m1 = mid if lt else up
                lt2 = down < m1
                cx[y] = 2 if lt2 else np.int8(lt)
                nxt[y + 1] = down if lt2 else m1
            ghost(nxt, width)
            front, nxt = nxt, front
        end, best = end_site(front, width, 1)
        rows[n_bonds] = end
        for x in range(n_bonds - 1, -1, -1):
            k = choice[x, rows[x + 1]]
            ks[x] = k
            rows[x] = wrap(rows[x + 1] + 1 - k, width)
        return best

    @njit()
    def tilted_site(field, ext, choice, rows, ks):
        length, wc = field.shape
        front, nxt = ext[0], ext[1]
        for i in range(wc):
            front[i + 1] = field[0, i]
        ghost(front, wc)
        for x in range(1, length):
            a = x & 1  # predecessors of site i: i + a (k = 0), i - 1 + a (k = 1)
            fx = field[x]
            cx = choice[x]
            for i in range(wc):
                c0 = front[i + 1 + a]
                c1 = front[i + a]
                b1 = c1 < c0
                cx[i] = np.int8(b1)
                nxt[i + 1] = (c1 if b1 else c0) + fx[i]
            ghost(nxt, wc)
            front, nxt = nxt, front
        end, best = end_site(front, wc, 1)
        rows[length - 1] = end
        for x in range(length - 1, 0, -1):
            k = choice[x, rows[x]]
            ks[x - 1] = k
            rows[x - 1] = wrap(rows[x] + (x & 1) - k, wc)
        return best

    @njit()
    def tilted_bond(bonds, ext, choice, rows, ks):
        n_bonds, wc = bonds.shape[0], bonds.shape[2]
        front, nxt = ext[0], ext[1]
        for i in range(wc + 2):
            front[i] = 0
        for x in range(n_bonds):
            a = (x + 1) & 1  # into site i of column x + 1: from i + a (k = 0), i - 1 + a (k = 1)
            b0, b1 = bonds[x, 0], bonds[x, 1]
            cx = choice[x]
            for i in range(wc):
                c0 = front[i + 1 + a] + b0[i]
                c1 = front[i + a] + b1[i]
                lt = c1 < c0
                cx[i] = np.int8(lt)
                nxt[i + 1] = c1 if lt else c0
            ghost(nxt, wc)
            front, nxt = nxt, front
        end, best = end_site(front, wc, 1)
        rows[n_bonds] = end
        for x in range(n_bonds - 1, -1, -1):
            k = choice[x, rows[x + 1]]
            ks[x] = k
            rows[x] = wrap(rows[x + 1] + ((x + 1) & 1) - k, wc)
        return best

    @njit()
    def refresh_sites(field, rows, ks, top):
        for x in range(rows.shape[0]):
            field[x, rows[x]] = np.random.randint(0, top)  # noqa: NPY002 (numba's RNG)

    @njit()
    def refresh_bonds(field, rows, ks, top):
        for x in range(ks.shape[0]):
            field[x, ks[x], rows[x + 1]] = np.random.randint(0, top)  # noqa: NPY002

    def kernels(band, refresh, bond):
        @njit()
        def workspace(field):
            wc = field.shape[-1]
            length = field.shape[0] + bond
            ext = np.empty((2, wc + 2), dtype=field.dtype)  # the front and the next one
            choice = np.empty((field.shape[0], wc), dtype=np.int8)
            return ext, choice, np.empty(length, np.int64), np.empty(length - 1, np.int8)

        @njit()
        def solve(field):
            ext, choice, rows, ks = workspace(field)
            energy = band(field, ext, choice, rows, ks)
            return rows, ks, energy

        @njit()
        def run_sample(field, steps, bits, seed):
            np.random.seed(seed)  # noqa: NPY002 (numba's per-thread generator)
            ext, choice, rows, ks = workspace(field)
            top = 1 << bits
            for _ in range(steps):
                band(field, ext, choice, rows, ks)
                refresh(field, rows, ks, top)

        @njit()
        def run_serial(fields, steps, bits, seed):
            for s in range(fields.shape[0]):
                run_sample(fields[s], steps, bits, seed + s)

        @njit(parallel=True)
        def run_parallel(fields, steps, bits, seed):
            for s in numba.prange(fields.shape[0]):
                run_sample(fields[s], steps, bits, seed + s)

        return NumbaKernels(solve, run_serial, run_parallel)

    return {
        ("square", "site"): kernels(square_site, refresh_sites, 0),
        ("square", "bond"): kernels(square_bond, refresh_bonds, 1),
        ("tilted", "site"): kernels(tilted_site, refresh_sites, 0),
        ("tilted", "bond"): kernels(tilted_bond, refresh_bonds, 1),
    }


# --- the check against jaxshear.find_band --------------------------------------------
CHECK_SIZES = {
    "square": ((2, 3), (3, 4), (7, 5), (16, 16), (33, 17)),
    "tilted": ((2, 4), (3, 4), (7, 6), (16, 16), (33, 18)),
}


def check_fields(lattice, disorder, length, width, bits, seed=0):
    """Public fields (samples last) to check with: random levels of ``bits`` bits, two
    tie-heavy ones (levels 0 and 1, and 0 to 2) and a constant one (all paths tie)."""
    rng = np.random.default_rng([seed, length, width, int(disorder == "bond")])
    shape = (length - 1, width, len(STEPS[lattice])) if disorder == "bond" else (length, width)
    tops = (2**bits, 2**bits, 2, 3, 1)
    return np.stack([rng.integers(0, top, size=shape) for top in tops], axis=-1).astype(np.int32)


def check_baseline(lattice, disorder, numba_kernels=None, sizes=None, bits=20, steps=3):
    """Check the NumPy baseline (and the numba one, if given) of (lattice, disorder)
    against ``jaxshear.find_band``: rows, step indices and energies of random, tie-heavy
    and constant fields at every size; then that ``steps`` steps refresh exactly the
    band's cells (the fields start above the refresh levels, so every refreshed cell
    changes). Raises AssertionError naming what disagrees."""
    import jaxshear

    where = f"{lattice} {disorder}"
    for length, width in sizes or CHECK_SIZES[lattice]:
        public = check_fields(lattice, disorder, length, width, bits)
        field = baseline_layout(public, lattice, disorder)
        rows, ks, energy = numpy_band(field, lattice, disorder)
        for s in range(public.shape[-1]):
            band = jaxshear.find_band(public[..., s], lattice, disorder)
            size = f"{where}, L={length} W={width}, sample {s}"
            assert np.array_equal(public_rows(rows[:, s], lattice), band.rows), (
                f"NumPy baseline rows disagree with find_band ({size})"
            )
            assert np.array_equal(ks[:, s], band.step_index), f"NumPy steps disagree ({size})"
            assert energy[s] == band.energy, f"NumPy energy disagrees ({size})"
            if numba_kernels is not None:
                r, k, e = numba_kernels.solve(np.ascontiguousarray(field[..., s]))
                assert np.array_equal(public_rows(r, lattice), band.rows), (
                    f"numba baseline rows disagree with find_band ({size})"
                )
                assert np.array_equal(k, band.step_index), f"numba steps disagree ({size})"
                assert e == band.energy, f"numba energy disagrees ({size})"
        _check_refresh(lattice, disorder, field, numba_kernels, bits, steps, where)


def _band_cells(field, rows, ks, disorder):
    """Boolean mask of a band's cells in one sample's baseline field."""
    mask = np.zeros(field.shape, dtype=bool)
    if disorder == "bond":
        mask[np.arange(ks.size), ks, rows[1:]] = True
    else:
        mask[np.arange(rows.size), rows] = True
    return mask


def _check_refresh(lattice, disorder, field, numba_kernels, bits, steps, where):
    top = 2**bits
    lifted = field + top  # the same bands (every band has the same number of cells)
    batch = lifted.copy()
    numba_fields = np.ascontiguousarray(np.moveaxis(lifted, -1, 0))
    new = np.random.default_rng(1).integers(0, top, size=(steps, lifted.shape[0], 1))
    for t in range(steps):
        before = batch.copy()
        rows, ks = numpy_step(batch, new[t].astype(batch.dtype), lattice, disorder)
        for s in range(batch.shape[-1]):
            mask = _band_cells(before[..., s], rows[:, s], ks[:, s], disorder)
            changed = batch[..., s] != before[..., s]
            if t == 0:
                assert np.array_equal(changed, mask), f"NumPy refresh, not the band ({where})"
            else:  # a refreshed cell may be drawn again with its own level
                assert not np.any(changed & ~mask), f"NumPy refresh off the band ({where})"
            if t == 0 and numba_kernels is not None:
                one = numba_fields[s].copy()
                numba_kernels.run_serial(one[None], 1, bits, s)
                changed = one != numba_fields[s]
                assert np.array_equal(changed, mask), f"numba refresh, not the band ({where})"
                assert np.all(one[changed] < top), f"numba levels out of range ({where})"
