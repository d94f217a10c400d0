"""The observables: the registry of what each one means, what raw per-step record it
needs and its units; the kernels emit exact integer records per step, which this module
turns into values on the host. What each observable is: docs/model.md ("Time and
observables").
"""

from __future__ import annotations

import dataclasses

import numpy as np

# Raw per-step records emitted by the kernel (all exact integers).
RECORDS = ("band_sum", "offband_sum", "hamming", "jump", "hash", "displacement")
MISSING_AT_ZERO = ("hamming", "jump")  # records that compare with the previous band


@dataclasses.dataclass(frozen=True)
class Observable:
    name: str
    long_name: str  # what it is, with what it counts or measures
    units: str  # UDUNITS: "1" for densities, counts and positions (the meaning in long_name)
    record: str  # the raw record it is computed from
    paper: str  # where the paper shows it


OBSERVABLES = {
    o.name: o
    for o in (
        Observable(
            "mean_density",
            "mean density of the cells off the shear band",
            "1",
            "offband_sum",
            "Fig. 2 (as 1 - <rho>)",
        ),
        Observable(
            "hamming_distance",
            "Hamming distance between successive shear bands: the number of positions "
            "where they differ (columns for sites, bond positions for bonds)",
            "1",
            "hamming",
            "Fig. 3a",
        ),
        Observable(
            "band_density",
            "mean density along the shear band before its refresh",
            "1",
            "band_sum",
            "Fig. 3b (as 0.5 - rho_SB)",
        ),
        Observable(
            "band_jump",
            "mean shortest periodic displacement between successive shear bands, in rows "
            "(lattice spacings in y) per column",
            "1",
            "jump",
            "text: jumps of the band get smaller as time grows",
        ),
        Observable(
            "band_displacement",
            "transverse displacement of the shear band in rows (lattice spacings in y), "
            "unwrapped: y(L - 1) - y(0) summed over its steps",
            "1",
            "displacement",
            "none (KPZ: its spread grows as L**(2/3) for the ground state)",
        ),
        Observable(
            "band_hash",
            "hash of the shear band's cells (a diagnostic to compare trajectories)",
            "1",
            "hash",
            "none: sum over x of (c_x + 1) * 16807**x mod 2**31 - 1, c_x the band's cell",
        ),
    )
}
NAMES = tuple(OBSERVABLES)
DEFAULT = ("mean_density", "hamming_distance", "band_density")  # the paper's figures


def check_observables(names) -> tuple[str, ...]:
    """Validated observables in canonical order."""
    if isinstance(names, str):
        names = (names,)
    names = tuple(names)
    for n in names:
        if n not in OBSERVABLES:
            raise ValueError(f"observables: unknown observable {n!r}; known: {NAMES}")
    if len(set(names)) != len(names):
        raise ValueError(f"observables must not repeat, got {names}")
    return tuple(n for n in NAMES if n in names)


def records_for(names: tuple[str, ...]) -> tuple[str, ...]:
    needed = {OBSERVABLES[n].record for n in names}
    return tuple(r for r in RECORDS if r in needed)


def to_value(
    name: str,
    raw_sum,
    count,
    *,
    grid: tuple[int, int],
    band_cells: int,
    off_cells: int,
    length: int = 1,
) -> np.ndarray:
    """Mean over ``count`` steps of an observable from its summed raw record (float64).

    raw_sum: integer sums over the steps of the record (any array of ints, Python ints
    included); count: number of steps (>= 1), broadcast against raw_sum. grid = (k, 2c):
    a level m stands for the density (m + c) / 2**k, so the mean density of n cells with
    level sum S is (2 S + 2c n) / (2**(k + 1) n). The ratio is formed in Python integers
    and rounded once, so it is exact to the last bit whatever the size.
    """
    k, c2 = grid
    raw = np.asarray(raw_sum, dtype=object)
    counts = np.broadcast_to(np.asarray(count, dtype=object), raw.shape)
    if name in ("hamming_distance", "band_hash", "band_displacement"):
        ratio = np.frompyfunc(lambda r, c: int(r) / int(c), 2, 1)
    elif name == "band_jump":
        ratio = np.frompyfunc(lambda r, c: int(r) / (int(c) * length), 2, 1)
    else:
        n = off_cells if name == "mean_density" else band_cells
        scale = 2 ** (k + 1) * n
        ratio = np.frompyfunc(lambda r, c: (2 * int(r) + c2 * n * int(c)) / (scale * int(c)), 2, 1)
    return ratio(raw, counts).astype(np.float64)
