"""Nulls: what a claim is measured against. The shuffled-field null for a density profile
next to the band (the same field values, permuted, with their own minimal path), the
homogeneous null model of refresh ages and counts, the density profile against the band,
the clusters of a set of cells against as many cells placed at random, and the check that
two results are paired before a paired comparison is made."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jaxshear.analysis.series import mean_sem


def band_profile(field: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean density against the signed row distance from the band (PRL 84, 3851: the band
    "trapped in the middle" of a dense "canyon").

    field: site field (L, W), NaN off the lattice (tilted); rows: the band's row in each
    column (L,). Returns (offsets -W/2 .. W/2 - 1, mean over columns of the density at
    row rows[x] + offset, NaN cells left out)."""
    field = np.asarray(field, dtype=float)
    length, width = field.shape
    offsets = np.arange(-(width // 2), width - width // 2)
    idx = (np.asarray(rows)[:, None] + offsets[None, :]) % width
    vals = field[np.arange(length)[:, None], idx]
    count = np.sum(np.isfinite(vals), axis=0)
    total = np.sum(np.where(np.isfinite(vals), vals, 0.0), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return offsets, np.where(count > 0, total / count, np.nan)


def homogeneous_age_distribution(t: int, f: float, n_bins: int = 33) -> np.ndarray:
    """Expected age distribution at time t of the homogeneous null model, in the bins of
    the ``age_distribution`` observable ([2^b, 2^(b+1)), b = 0..n_bins-1): every step
    refreshes the same number of cells, chosen uniformly at random, so that each cell is
    refreshed at each step with probability f, independently across steps (the model's
    ``refreshed_fraction``: band cells / cells, times 2w + 1 with a refresh zone). The age is
    the steps since the last refresh (1 .. t) or t + 1 for a cell never refreshed, so
    P(age >= a) = (1 - f)^(a - 1) for 1 <= a <= t + 1 and 0 beyond: ages are geometric,
    truncated at t + 1. Exact; sums to 1."""
    edges = 2.0 ** np.arange(n_bins + 1)

    def survival(a):
        return np.where(a <= t + 1, (1.0 - f) ** (a - 1), 0.0)

    return survival(edges[:-1]) - survival(edges[1:])


def homogeneous_refresh_fraction(t, f: float, k: int) -> np.ndarray:
    """Expected fraction of the cells refreshed at least k times in t steps in the
    homogeneous null model (see :func:`homogeneous_age_distribution`): P(Binomial(t, f)
    >= k), exact, for an array of t >= 0 and a small k >= 1."""
    t = np.asarray(t, dtype=float)
    below = np.zeros_like(t)
    binom = np.ones_like(t)  # C(t, j), built up j by j
    for j in range(k):
        if j > 0:
            binom = binom * (t - (j - 1)) / j
        below = below + np.where(t >= j, binom * f**j * (1.0 - f) ** np.maximum(t - j, 0), 0.0)
    return np.clip(1.0 - below, 0.0, 1.0)


def near_far(offsets, profiles, near=(1, 3), far: int = 20):
    """Per profile (rows of ``profiles``, against row ``offsets`` from the band) the mean
    density at |offset| in [near[0], near[1]] and at |offset| >= far."""
    off = np.abs(np.asarray(offsets))
    profiles = np.atleast_2d(np.asarray(profiles, dtype=float))
    a = np.nanmean(profiles[:, (off >= near[0]) & (off <= near[1])], axis=1)
    b = np.nanmean(profiles[:, off >= far], axis=1)
    return a, b


@dataclass(frozen=True)
class ShuffledNull:
    """The near-minus-far density excess next to the band in the data (``excess``,
    ``excess_err`` over fields) and in shuffled copies of the same fields (``null``,
    ``null_err`` over fields and shuffles), with ``ratio`` = excess / null."""

    excess: float
    excess_err: float
    null: float
    null_err: float
    shuffles: int

    @property
    def ratio(self) -> float:
        return self.excess / self.null if self.null else float("nan")

    @property
    def z(self) -> float:
        """(excess - null) in combined standard errors."""
        return float((self.excess - self.null) / np.hypot(self.excess_err, self.null_err))


def shuffled_field_null(
    fields,
    lattice: str = "square",
    disorder: str = "site",
    shuffles: int = 4,
    seed: int = 0,
    near=(1, 3),
    far: int = 20,
) -> ShuffledNull:
    """Is the density next to the band higher than a minimal path alone makes it? For
    each site field (fields: (samples, L, W), NaN off the lattice), the excess of the mean
    density at row distance ``near`` over that at >= ``far`` from its band, against the
    same excess in ``shuffles`` copies of the field whose values are randomly permuted
    among its cells (fixed ``seed``), each with its own minimal path
    (:func:`jaxshear.find_band`). A minimal path selects low cells and leaves higher ones
    beside it even in a field without structure; the data's excess beyond this null is
    the structure the dynamics built."""
    if disorder != "site":
        raise ValueError(f"disorder: {disorder!r}; the shuffled-field null takes site fields")
    from jaxshear.ensemble.fields import find_band

    fields = np.asarray(fields, dtype=float)
    rng = np.random.default_rng(seed)
    data, null = [], []
    for field in fields:
        band = find_band(field, lattice, disorder)
        off, prof = band_profile(field, band.rows)
        a, b = near_far(off, prof, near, far)
        data.append(a[0] - b[0])
        cells = np.isfinite(field)
        for _ in range(shuffles):
            shuffled = field.copy()
            shuffled[cells] = rng.permutation(field[cells])
            band = find_band(shuffled, lattice, disorder)
            off, prof = band_profile(shuffled, band.rows)
            a, b = near_far(off, prof, near, far)
            null.append(a[0] - b[0])
    m, e = mean_sem(np.array(data))
    nm, ne = mean_sem(np.array(null))
    return ShuffledNull(m, e, nm, ne, shuffles)


def cluster_sizes(mask) -> np.ndarray:
    """Sizes of the 4-neighbour clusters of the True cells of a 2-D ``mask`` (L, W): open
    in x (axis 0), periodic in y (axis 1), as the lattice is. Hook-and-jump connected
    components in NumPy (each edge hooks the larger root onto the smaller, then pointer
    jumping to the roots; repeated until no edge joins two roots: a few passes for small
    clusters, more for long winding ones)."""
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2:
        raise ValueError(f"mask: shape {mask.shape}; a cluster count needs a 2-D (L, W) mask")
    idx = np.arange(mask.size).reshape(mask.shape)
    ux = idx[:-1][mask[:-1] & mask[1:]]  # x-neighbours, open ends
    vx = idx[1:][mask[:-1] & mask[1:]]
    up = np.roll(mask, -1, axis=1)
    uy = idx[mask & up]  # y-neighbours, periodic
    vy = np.roll(idx, -1, axis=1)[mask & up]
    u, v = np.concatenate([ux, uy]), np.concatenate([vx, vy])
    root = np.arange(mask.size)
    while True:
        ru, rv = root[u], root[v]
        apart = ru != rv
        if not apart.any():
            break
        ru, rv = ru[apart], rv[apart]
        np.minimum.at(root, np.maximum(ru, rv), np.minimum(ru, rv))
        while True:  # pointer jumping: every cell to its root
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt
    counts = np.bincount(root[mask.ravel()], minlength=mask.size)
    return counts[counts > 0]


def random_placement_null(mask, placements: int = 100, seed: int = 0) -> np.ndarray:
    """(largest cluster, mean cluster size) of ``placements`` random placements of as many
    cells as ``mask`` holds on its lattice (:func:`cluster_sizes`; fixed ``seed``): what
    cells with no tendency to gather give. Returns an array (placements, 2)."""
    mask = np.asarray(mask, dtype=bool)
    rng = np.random.default_rng(seed)
    k = int(mask.sum())
    out = np.zeros((placements, 2))
    for i in range(placements):
        m = np.zeros(mask.size, bool)
        m[rng.choice(mask.size, k, replace=False)] = True
        s = cluster_sizes(m.reshape(mask.shape))
        if s.size:
            out[i] = s.max(), s.mean()
    return out


class NotPaired(ValueError):
    """Two results are not paired samples (different seeds, samples or initial fields)."""


def _initial_means(ds, n):
    """Each sample's mean density of the whole initial field at size ``n``, rebuilt from
    the off-band mean and the band density at t = 0 (both records of the same field, so
    the value does not depend on which band the scene's rule drew there), or None where
    the two are not recorded (or the file's scene cannot be read)."""
    import tomllib

    from jaxshear.core.lattice import lattice_of

    r = ds.sel(size=n)
    names = ("mean_density_per_sample", "band_density_per_sample")
    if not all(v in r for v in names):
        return None
    try:  # the lattice of size n, from the scene the file records (its TOML)
        scene = tomllib.loads(str(ds.attrs["scene"]))
        lat = lattice_of(
            scene["lattice"],
            scene["disorder"],
            size=int(n),
            branches=scene.get("branches", 2),
            segments=scene.get("segments", 2),
        )
    except (KeyError, ValueError, TypeError, tomllib.TOMLDecodeError):
        return None
    count = int(r["n_samples"]) if "n_samples" in r else None  # (beyond it: padding)
    off, band = (np.asarray(r[v].isel(point=0).values[:count], np.float64) for v in names)
    b = lat.band_cells
    return (off * (lat.n_cells - b) + band * b) / lat.n_cells


def pairing(a, b, size=None) -> str:
    """Why two results (xarray Datasets of result files) are not paired, or "" if they
    are: the same ``seed`` attribute, the same first sample and number of samples (at
    ``size``, or at every size they share), and the same initial fields. The fields are
    compared through each sample's mean density of the whole initial field, rebuilt from
    <rho> off the band and rho_SB at t = 0 (equal to 1e-12 relative: the band at t = 0
    differs between band rules, temperatures for one, and with it the split into off-band
    and band cells), or, where rho_SB is not recorded, through <rho>(0) bit for bit."""
    seed_a, seed_b = a.attrs.get("seed"), b.attrs.get("seed")
    if seed_a is None or seed_b is None or int(seed_a) != int(seed_b):
        return f"seed: {seed_a} against {seed_b}; paired samples need one seed"
    sizes = [size] if size is not None else sorted(set(a["size"].values) & set(b["size"].values))
    if not sizes:
        return "size: the results share no size"
    for n in sizes:
        ra, rb = a.sel(size=n), b.sel(size=n)
        for name in ("first_sample", "n_samples"):
            if name in ra and name in rb and int(ra[name]) != int(rb[name]):
                return f"{name} at N = {n}: {int(ra[name])} against {int(rb[name])}"
        fa, fb = _initial_means(a, n), _initial_means(b, n)
        if fa is not None and fb is not None:
            if fa.shape != fb.shape or not np.allclose(fa, fb, rtol=1e-12, atol=0):
                return f"initial fields at N = {n}: each sample's mean initial density differs"
            continue
        var = "mean_density_per_sample"
        if var in ra and var in rb:
            fa = np.asarray(ra[var].isel(point=0).values)
            fb = np.asarray(rb[var].isel(point=0).values)
            if fa.shape != fb.shape or not np.array_equal(fa, fb, equal_nan=True):
                return f"initial fields at N = {n}: each sample's <rho>(0) differs"
    return ""


def require_paired(a, b, size=None) -> None:
    """Raise :class:`NotPaired` (one line: the field that differs) unless two results are
    paired (:func:`pairing`); call it before any paired bootstrap or paired difference."""
    why = pairing(a, b, size)
    if why:
        raise NotPaired(f"not paired: {why}")
