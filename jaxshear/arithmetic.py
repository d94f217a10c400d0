"""Arithmetic modes: how densities are stored and how path sums are computed.

Every drawn density comes from one canonical 32-bit random word u (see
:mod:`jaxshear.rng`) as an integer level m on a fixed-point grid of k bits,
rho = (m + c) / 2**k (:mod:`jaxshear.distributions`). For the default uniform law
m = u >> (32 - k) and c = 1/2, the midpoint of the k-bit bin,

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
        """Largest level of the uniform distribution at this bit depth."""
        return 2**self.bits - 1

    def check_size(
        self, n_cells: int, max_level: int | None = None, law: str | None = None
    ) -> None:
        """Refuse a lattice whose exact running total could overflow int64. ``max_level``:
        the largest level of the scene's laws; ``law``: which field sets it (e.g.
        "initial.cap = 1e+12"), named in the message instead of the bit depth when given."""
        top = self.max_level if max_level is None else max_level
        if n_cells * top > INT64_MAX:
            largest = INT64_MAX // top
            if law is not None:
                raise ValueError(
                    f"{law} puts the densities up to level {top} at bits={self.bits}: a lattice "
                    f"of {n_cells} cells could overflow the int64 running total (n_cells * "
                    f"largest level must be <= 2**63 - 1); lower it, or use at most {largest} cells"
                )
            bits_ok = max((b for b in range(0, 33) if n_cells * (2**b - 1) <= INT64_MAX), default=0)
            hint = f"use bits <= {bits_ok}, or" if bits_ok >= 1 else "use"
            raise ValueError(
                f"a lattice of {n_cells} cells at bits={self.bits} could overflow the int64 "
                f"running total (n_cells * (2**bits - 1) must be <= 2**63 - 1): {hint} at "
                f"most {largest} cells at bits={self.bits}"
            )

    def path_dtype(self, max_path: int):
        """dtype of stored densities and path sums, for path sums up to ``max_path``."""
        if self.mode == "float32":
            return jnp.float32
        if self.mode == "float64":
            return jnp.float64
        return jnp.int32 if max_path <= INT32_MAX else jnp.int64
