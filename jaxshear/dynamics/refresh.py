"""The refresh rule: which cells get fresh densities once a step's band is found, and
their fresh draws. The paper's rule (width 0) refreshes the band's cells; a refresh zone of
width w > 0 (a shear band of finite width) also refreshes, in each column, the w lattice
sites on either side of the band's site in that column: rows y +- 1, ..., +- w on the
square lattice, y +- 2, ..., +- 2w on the tilted one (a column's own sites), periodic in
y. Defined for site disorder on the square and tilted lattices; docs/model.md ("The
refresh zone").

The refreshed cells of a step are the band's cells first (in the band's order), then the
zone's, offset by offset (-1, +1, -2, +2, ...; compact sites j + d mod Wc), so that the
band's cells get the words of the paper's rule (:func:`jaxshear.core.rng.refresh_words`) and
the offset at position p of that list the words of :func:`jaxshear.core.rng.zone_words`
(seed, sample, step, p): every draw
is the same whatever the batch, the devices, a resume, and the zone's width (a wider zone
refreshes a narrower one's cells with the same levels).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from jaxshear.core import rng


@dataclasses.dataclass(frozen=True)
class Zone:
    """The refreshed cells: the band's and ``width`` sites on either side in each column."""

    width: int = 0

    def check(self, lattice) -> None:
        """Refuse a width the lattice does not define, in one line that names the rule."""
        w = self.width
        if isinstance(w, bool) or not isinstance(w, int) or w < 0:
            raise ValueError(f"refresh_width must be an integer >= 0, got {w!r}")
        if w == 0:
            return
        if lattice.is_hierarchical:
            raise ValueError(
                f"refresh_width = {w}: a refresh zone is not defined on the hierarchical "
                "lattice (its columns have no rows beside a bond); use 0"
            )
        if lattice.is_bond:
            raise ValueError(
                f"refresh_width = {w}: a refresh zone is defined for site disorder only "
                "(a bond has no sites beside it in its column); use 0"
            )
        most = (lattice.compact_width - 1) // 2
        if w > most:
            raise ValueError(
                f"refresh_width = {w}: the zone's 2w + 1 sites must be distinct in a column "
                f"of {lattice.compact_width} sites: at most {most} at width W = "
                f"{lattice.width} on the {lattice.kind} lattice"
            )

    @property
    def offsets(self) -> tuple[int, ...]:
        """The compact offsets of the zone's cells beside the band, in order."""
        return tuple(s * d for d in range(1, self.width + 1) for s in (-1, 1))

    def cells(self, lattice) -> int:
        """Cells refreshed per step."""
        return lattice.band_cells * (1 + len(self.offsets))

    def index(self, lattice, band) -> tuple:
        """Internal-layout index of one sample's refreshed cells (one array per axis of the
        field, each (cells,)): the band's (:meth:`jaxshear.core.lattice.Lattice.band_index`),
        then the zone's."""
        at = lattice.band_index(band.j, band.k)
        if not self.width:
            return at
        x = jnp.arange(lattice.length)
        wc = lattice.compact_width
        xs = [x] + [x] * len(self.offsets)
        js = [band.j] + [(band.j + d) % wc for d in self.offsets]
        return jnp.concatenate(xs), jnp.concatenate(js).astype(band.j.dtype)

    def words(self, lattice, key, t):
        """The canonical words of the refreshed cells at step t, (cells,) uint32."""
        band = rng.refresh_words(key, t, lattice.band_cells)
        if not self.width:
            return band
        n = lattice.length
        zone = [rng.zone_words(key, t, p, n) for p in range(len(self.offsets))]
        return jnp.concatenate([band, *zone])

    def fraction(self, lattice) -> float:
        """The fraction of the lattice's cells refreshed per step."""
        return self.cells(lattice) / lattice.n_cells


PAPER = Zone(0)
