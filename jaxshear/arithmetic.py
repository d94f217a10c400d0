"""Arithmetic modes: how densities are stored and how path sums are computed.

Every drawn density comes from one canonical 32-bit random word u (see
:mod:`jaxshear.rng`). With a bit depth k, its integer level is m = u >> (32 - k) and its
value is the midpoint of the k-bit bin,

    rho = (2 m + 1) / 2**(k + 1),       0 <= m < 2**k,

so that rho is uniform on the grid of bin midpoints in (0, 1) with mean exactly 1/2.
Every mode uses these values; the modes differ in how path sums are formed:

- ``exact`` (default, k = 20): densities are stored as the integers m and paths are
  summed in integers, so every result is exact and independent of batching and device.
  Because every band has the same number of cells, comparing sums of m compares
  energies. Path sums are int32 when the largest possible sum, band_cells * (2**k - 1),
  is at most 2**31 - 1, otherwise int64.
- ``float32`` (default k = 23, at most 23 so that every value is a float32): paths
  summed in float32, rounding once per column.
- ``float64`` (default k = 32): paths summed in float64; exact while
  L * 2**33 < 2**53, so its bands equal those of ``exact`` with the same k.

Running totals (the sum of m over all cells, for the mean density) are exact int64 in
every mode; they need n_cells * (2**k - 1) <= 2**63 - 1, which is checked.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

MODES = ("exact", "float32", "float64")
DEFAULT_BITS = {"exact": 20, "float32": 23, "float64": 32}
MAX_BITS = {"exact": 32, "float32": 23, "float64": 32}
INT32_MAX = 2**31 - 1
INT64_MAX = 2**63 - 1


@dataclasses.dataclass(frozen=True)
class Arithmetic:
    """A validated arithmetic mode and bit depth."""

    mode: str = "exact"
    bits: int | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"arithmetic must be one of {MODES}, got {self.mode!r}")
        bits = DEFAULT_BITS[self.mode] if self.bits is None else self.bits
        if isinstance(bits, bool) or not isinstance(bits, int | np.integer):
            raise TypeError(f"bits must be an integer, got {bits!r}")
        if not 1 <= bits <= MAX_BITS[self.mode]:
            raise ValueError(
                f"bits must be between 1 and {MAX_BITS[self.mode]} in {self.mode} mode, got {bits}"
            )
        object.__setattr__(self, "bits", int(bits))

    @property
    def max_level(self) -> int:
        return 2**self.bits - 1

    def check_size(self, n_cells: int) -> None:
        """Refuse a lattice whose exact running total could overflow int64."""
        if n_cells * self.max_level > INT64_MAX:
            largest = INT64_MAX // self.max_level
            bits_ok = max(b for b in range(0, 33) if n_cells * (2**b - 1) <= INT64_MAX)
            hint = f"use bits <= {bits_ok}, or" if bits_ok >= 1 else "use"
            raise ValueError(
                f"a lattice of {n_cells} cells at bits={self.bits} could overflow the int64 "
                f"running total (n_cells * (2**bits - 1) must be <= 2**63 - 1): {hint} at "
                f"most {largest} cells at bits={self.bits}"
            )

    def path_dtype(self, band_cells: int):
        """dtype of stored densities and path sums for bands of ``band_cells`` cells."""
        if self.mode == "float32":
            return jnp.float32
        if self.mode == "float64":
            return jnp.float64
        return jnp.int32 if band_cells * self.max_level <= INT32_MAX else jnp.int64

    def levels(self, words):
        """Integer levels m (uint32) of canonical 32-bit words."""
        return words >> jnp.uint32(32 - self.bits)

    def encode(self, levels, dtype):
        """Stored representation of levels m: m itself (exact) or its value (float)."""
        if self.mode == "exact":
            return levels.astype(dtype)
        scale = jnp.asarray(2.0 ** -(self.bits + 1), dtype)
        return (levels.astype(dtype) * 2 + 1) * scale

    def decode(self, stored):
        """Integer levels m (int64) of stored densities (exact for every mode).

        Works on JAX arrays (inside kernels) and on NumPy arrays (on the host)."""
        xp = np if isinstance(stored, np.ndarray) else jnp
        if self.mode == "exact":
            return stored.astype(xp.int64)
        return xp.floor(stored * (2.0**self.bits)).astype(xp.int64)


def levels_of_values(values: np.ndarray, bits: int) -> np.ndarray:
    """k-bit levels m = floor(rho * 2**k) of densities in [0, 1) (each value to its bin)."""
    return np.floor(np.asarray(values, dtype=np.float64) * 2.0**bits).astype(np.int64)


def values_of_levels(levels: np.ndarray, bits: int) -> np.ndarray:
    """Densities (2 m + 1) / 2**(k + 1) as float64 (exact for k <= 51)."""
    return (2 * np.asarray(levels, dtype=np.float64) + 1) * 2.0 ** -(bits + 1)
