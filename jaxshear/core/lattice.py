"""Lattice geometry: steps, minimum sizes, and the public and internal array layouts. The
lattices, their steps and smallest sizes and the public layouts of site and bond fields:
docs/model.md ("Lattices", "Disorder").

Internal (compact) layout used by the kernels: each column holds only its Wc lattice
sites, indexed by j, so that the predecessor of site j through step k is site
(j + OFFSETS[k]) mod Wc of the previous column, with static offsets:

- square: j = y, Wc = W, offsets (+1, 0, -1);
- tilted: j = ((x + y) / 2) mod (W / 2) (a light-cone coordinate), Wc = W / 2,
  offsets (0, -1): a step -1 keeps j, a step +1 increases it by one.

An internal site field has shape (L, Wc). An internal bond field has shape
(L - 1, S, Wc) and is stored by destination: entry [x, k, j] is the bond through which
step k enters site j of column x + 1.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

DISORDERS = ("site", "bond")

# Smallest lattices: L >= 2 so that a band has at least one step, and W large enough
# that the steps of a site lead to distinct sites (so that a band's rows name its steps).
MIN_LENGTH = 2


def generations(size: int, base: int) -> int | None:
    """n with base**n == size (n >= 1), or None."""
    n, v = 0, 1
    while v < size:
        v, n = v * base, n + 1
    return n if v == size and n >= 1 else None


class Geometry:
    """What one lattice kind is: its steps and their compact offsets, its smallest width,
    how compact sites map to rows, its own rules on sizes and end rows, and the solver that
    finds its bands (``solver``, a name in :data:`jaxshear.bands.solvers.SOLVERS`): the
    transfer-matrix sweep for the square and tilted lattices, the block recursion for the
    hierarchical one."""

    name = ""
    steps: tuple[int, ...] = ()  # y-increments of a band's steps
    offsets: tuple[int, ...] = ()  # compact predecessor offsets, one per step
    min_width = 3
    solver = "sweep"

    @property
    def recursive(self) -> bool:
        """Bands from the block recursion (a lattice of blocks, not of columns of sites)."""
        return self.solver == "recursion"

    def compact_width(self, width: int) -> int:
        """Wc: lattice sites per column."""
        return width

    def rows(self, x, j, width: int):
        """Public row y of compact site j in column x (NumPy or JAX arrays)."""
        return j

    def site(self, x: int, row: int, width: int) -> int:
        """Compact index j of the site (x, row)."""
        return row

    def on_lattice(self, x: int, row: int) -> bool:
        """Whether (x, row) is a site of the lattice."""
        return True

    def check(self, disorder: str, length: int, width: int, branches: int, segments: int):
        """Raise ValueError naming the field, the value and the rule for a bad size."""
        if length < MIN_LENGTH:
            raise ValueError(f"length (L) must be >= {MIN_LENGTH}, got {length}")
        if width < self.min_width:
            raise ValueError(
                f"width (W) must be >= {self.min_width} on the {self.name} lattice, got {width}"
            )


class Square(Geometry):
    """Square lattice, first and second neighbours: steps -1, 0, +1; j = y."""

    name, steps, offsets, min_width = "square", (-1, 0, 1), (1, 0, -1), 3


class Tilted(Geometry):
    """45-degree tilted lattice, nearest neighbours: steps -1, +1; only sites with x + y
    even; j = ((x + y) / 2) mod (W / 2), so a step -1 keeps j and +1 increases it."""

    name, steps, offsets, min_width = "tilted", (-1, 1), (0, -1), 4

    def compact_width(self, width):
        return width // 2

    def rows(self, x, j, width):
        return (2 * j - x) % width

    def site(self, x, row, width):
        return (x + row) // 2 % (width // 2)

    def on_lattice(self, x, row):
        return (x + row) % 2 == 0

    def check(self, disorder, length, width, branches, segments):
        super().check(disorder, length, width, branches, segments)
        if width % 2:
            raise ValueError(f"width (W) must be even on the tilted lattice, got {width}")


class Hierarchical(Geometry):
    """The diamond hierarchical lattice of b branches of s segments, n generations: N =
    s**n bonds on a band (its columns), W = b**n rows; bands by the block recursion
    (:mod:`jaxshear.bands.hierarchical`), given by their rows; bonds only, fixed ends already."""

    name, min_width, solver = "hierarchical", 2, "recursion"

    def check(self, disorder, length, width, branches, segments):
        if disorder != "bond":
            raise ValueError(
                f"disorder must be 'bond' on the hierarchical lattice, got {disorder!r}"
            )
        if branches < 2 or segments < 2:
            raise ValueError(
                f"branches (b) and segments (s) must be >= 2 on the hierarchical "
                f"lattice, got b={branches}, s={segments}"
            )
        n = generations(length, segments)
        if n is None:
            raise ValueError(
                f"length (N) must be a power s**n (n >= 1) of segments s={segments} "
                f"on the hierarchical lattice, got {length}"
            )
        if width != branches**n:
            raise ValueError(
                f"width must be b**n = {branches**n} on the hierarchical lattice "
                f"with N = {length}, got {width}"
            )


GEOMETRIES = {g.name: g for g in (Square(), Tilted(), Hierarchical())}
LATTICES = tuple(GEOMETRIES)
STEPS = {name: g.steps for name, g in GEOMETRIES.items() if not g.recursive}
OFFSETS = {name: g.offsets for name, g in GEOMETRIES.items() if not g.recursive}
MIN_WIDTH = {name: g.min_width for name, g in GEOMETRIES.items()}


def check_geometry(
    lattice: str, disorder: str, length: int, width: int, branches: int = 2, segments: int = 2
) -> None:
    """Raise ValueError naming the field, the value and the rule if the geometry is bad."""
    if lattice not in LATTICES:
        raise ValueError(f"lattice must be one of {LATTICES}, got {lattice!r}")
    if disorder not in DISORDERS:
        raise ValueError(f"disorder must be one of {DISORDERS}, got {disorder!r}")
    for name, value in (
        ("length", length),
        ("width", width),
        ("branches", branches),
        ("segments", segments),
    ):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise TypeError(f"{name} must be an integer, got {value!r}")
    GEOMETRIES[lattice].check(disorder, length, width, branches, segments)


@dataclasses.dataclass(frozen=True)
class Lattice:
    """Geometry of one sample: lattice kind, disorder kind, L columns and W rows."""

    kind: str
    disorder: str
    length: int
    width: int
    branches: int = 2  # hierarchical lattice: b parallel branches
    segments: int = 2  # hierarchical lattice: s bonds in series

    def __post_init__(self) -> None:
        check_geometry(
            self.kind, self.disorder, self.length, self.width, self.branches, self.segments
        )
        object.__setattr__(self, "length", int(self.length))
        object.__setattr__(self, "width", int(self.width))

    @property
    def geometry(self) -> Geometry:
        return GEOMETRIES[self.kind]

    @property
    def is_hierarchical(self) -> bool:
        """Bands from the block recursion, not the sweep."""
        return self.geometry.recursive

    @property
    def has_bond_steps(self) -> bool:
        """Cells are bonds indexed by step (bonds off the hierarchical lattice): a band
        then has a step index per bond position, and bond fields the layouts (L - 1, W, S)
        public and (L - 1, S, Wc) internal."""
        return self.is_bond and not self.is_hierarchical

    @property
    def generations(self) -> int:
        """n of the hierarchical lattice (N = s**n)."""
        return generations(self.length, self.segments)

    @property
    def steps(self) -> tuple[int, ...]:
        return self.geometry.steps

    @property
    def offsets(self) -> tuple[int, ...]:
        return self.geometry.offsets

    @property
    def n_steps(self) -> int:
        return len(self.steps)

    @functools.cached_property
    def compact_width(self) -> int:
        """Wc: lattice sites per column."""
        return self.geometry.compact_width(self.width)

    @property
    def is_bond(self) -> bool:
        return self.disorder == "bond"

    @functools.cached_property
    def band_cells(self) -> int:
        """Cells (sites or bonds) on one band: L or L - 1."""
        if self.is_hierarchical:
            return self.length  # s**n bonds, one per column
        return self.length - 1 if self.is_bond else self.length

    @functools.cached_property
    def positions(self) -> int:
        """A band's positions, where two bands are compared (the Hamming distance):
        columns for sites and on the hierarchical lattice, bond positions (L - 1) for
        bonds of the square and tilted lattices."""
        return self.length - 1 if self.has_bond_steps else self.length

    @functools.cached_property
    def n_cells(self) -> int:
        """Cells (sites or bonds) of the lattice."""
        sites = self.length * self.compact_width
        if self.is_hierarchical:
            return self.length * self.width  # (b s)**n bonds
        if self.is_bond:
            return (self.length - 1) * self.compact_width * self.n_steps
        return sites

    @property
    def public_shape(self) -> tuple[int, ...]:
        if self.has_bond_steps:
            return (self.length - 1, self.width, self.n_steps)
        return (self.length, self.width)

    @property
    def internal_shape(self) -> tuple[int, ...]:
        if self.has_bond_steps:
            return (self.length - 1, self.n_steps, self.compact_width)
        return (self.length, self.compact_width)

    def band_index(self, j, k) -> tuple:
        """Internal-layout index of a band's cells from its compact sites ``j`` (L,) and
        steps ``k`` (L - 1,): (x, j_x) for sites and for the bonds of the hierarchical
        lattice, (x, k_x, j_{x+1}) for bond position x (NumPy or JAX arrays)."""
        if self.has_bond_steps:
            return (np.arange(self.length - 1), k, j[1:])
        return (np.arange(self.length), j)

    def rows(self, x: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Public row y of compact site j in column x (works on NumPy and JAX arrays)."""
        return self.geometry.rows(x, j, self.width)

    def compact_site(self, x: int, row: int) -> int:
        """Compact index j of the site (x, row)."""
        return self.geometry.site(x, row, self.width)

    def valid_mask(self) -> np.ndarray:
        """Boolean array of the public shape: True where a cell is part of the lattice."""
        return _index_maps(self)[2]

    def to_internal(self, public):
        """Gather a public-layout field (NumPy or JAX, trailing axes = public_shape)."""
        index = _index_maps(self)[0]
        lead = public.shape[: public.ndim - len(self.public_shape)]
        flat = public.reshape((*lead, -1))
        return flat[..., index]

    def to_public(self, internal, fill=np.nan) -> np.ndarray:
        """Scatter an internal-layout NumPy field back into the public layout."""
        internal = np.asarray(internal)
        index = _index_maps(self)[0]
        lead = internal.shape[: internal.ndim - len(self.internal_shape)]
        dtype = np.result_type(internal.dtype, np.min_scalar_type(fill))
        out = np.full((*lead, int(np.prod(self.public_shape))), fill, dtype=dtype)
        out[..., index.reshape(-1)] = internal.reshape((*lead, index.size))
        return out.reshape((*lead, *self.public_shape))


def lattice_of(
    lattice, disorder, size=None, length=None, width=None, branches=2, segments=2
) -> Lattice:
    """The Lattice of a size N (L = W = N; on the hierarchical lattice N = s**n, W = b**n)
    or of an explicit length and width."""
    if size is not None:
        if length is not None or width is not None:
            raise ValueError("give either size or length and width, not both")
        length = width = size
        if lattice in GEOMETRIES and GEOMETRIES[lattice].recursive:
            n = generations(size, segments) if isinstance(size, int) and size > 0 else None
            width = branches**n if n is not None else size
    if length is None or width is None:
        raise ValueError("give size, or both length and width")
    return Lattice(lattice, disorder, length, width, branches, segments)


@functools.cache
def _index_maps(lat: Lattice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flat public index of every internal cell, end-row order, public validity mask)."""
    length, _width, wc = lat.length, lat.width, lat.compact_width
    x = np.arange(length)[:, None]
    j = np.arange(wc)[None, :]
    y = lat.rows(x, j)  # (L, Wc) public row of every compact site
    if lat.has_bond_steps:
        offsets = np.asarray(lat.offsets)
        xs = np.arange(length - 1)[:, None, None]
        ks = np.arange(lat.n_steps)[None, :, None]
        src_j = (np.arange(wc)[None, None, :] + offsets[None, :, None]) % wc
        src_y = lat.rows(xs, src_j)
        index = np.ravel_multi_index(
            np.broadcast_arrays(xs, src_y, ks), lat.public_shape
        )  # (L-1, S, Wc)
    else:
        index = np.ravel_multi_index(np.broadcast_arrays(x, y), lat.public_shape)
    mask = np.zeros(int(np.prod(lat.public_shape)), dtype=bool)
    mask[index.reshape(-1)] = True
    # Order of the compact sites of the last column by increasing public row.
    end_order = np.argsort(y[-1], kind="stable")
    return index.astype(np.int32), end_order.astype(np.int32), mask.reshape(lat.public_shape)


def end_order(lat: Lattice) -> np.ndarray:
    """Compact indices of the last column's sites sorted by public row."""
    return _index_maps(lat)[1]


def check_ends(lat: Lattice, start_row: int | None, end_row: int | None) -> None:
    """Refuse end rows the band cannot have: off the lattice, an end without a start, or
    an end out of reach of the start (ValueError naming the field, the value and the rule)."""
    for name, row, x in (
        ("start_row", start_row, 0),
        ("end_row", end_row, lat.length - 1),
    ):
        if row is None:
            continue
        if lat.is_hierarchical:
            raise ValueError(
                f"{name}: the hierarchical lattice's band has fixed ends "
                "already (it spans the whole lattice)"
            )
        if isinstance(row, bool) or not isinstance(row, int) or not 0 <= row < lat.width:
            raise ValueError(f"{name} must be a row in [0, {lat.width}), got {row!r}")
        if not lat.geometry.on_lattice(x, row):
            raise ValueError(
                f"{name} must have x + y even on the {lat.kind} lattice (x = {x}), got {row}"
            )
    if end_row is not None and start_row is None:
        raise ValueError(
            "end_row needs start_row (point-to-point); for one fixed end use "
            "start_row (point-to-line)"
        )
    if end_row is not None:
        apart = min(
            (end_row - start_row) % lat.width,
            (start_row - end_row) % lat.width,
        )
        if apart > lat.length - 1:
            raise ValueError(
                f"end_row must be reachable from start_row {start_row} in L - 1 = "
                f"{lat.length - 1} steps (at most L - 1 rows apart, periodic in W = "
                f"{lat.width}), got {end_row} ({apart} rows apart)"
            )
