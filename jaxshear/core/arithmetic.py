"""Arithmetic modes: how densities are stored and how path sums are computed
(:class:`Arithmetic`: the mode, its bit depth, the path dtype, the int64 running-total
check). The modes, bit depths, integer widths and when each is exact: docs/arithmetic.md.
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
    def exact(self) -> bool:
        """Integer levels and integer path sums (no rounding anywhere)."""
        return self.mode == "exact"

    @property
    def exact_integers(self) -> int | None:
        """Float modes: integers are exact below this (2**24 in float32, 2**53 in float64);
        None in exact mode."""
        return {"float32": 2**24, "float64": 2**53}.get(self.mode)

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
                fix = f"lower it, or use at most {largest} cells" if largest else "lower it"
                raise ValueError(
                    f"{law} puts the densities up to level {_count(top)} at bits={self.bits}: "
                    f"a lattice of {_count(n_cells)} cells could overflow the int64 running "
                    f"total (n_cells * largest level must be <= 2**63 - 1); {fix}"
                )
            bits_ok = max((b for b in range(0, 33) if n_cells * (2**b - 1) <= INT64_MAX), default=0)
            hint = f"use bits <= {bits_ok}, or" if bits_ok >= 1 else "use"
            raise ValueError(
                f"a lattice of {_count(n_cells)} cells at bits={self.bits} could overflow the "
                f"int64 running total (n_cells * (2**bits - 1) must be <= 2**63 - 1): {hint} at "
                f"most {largest} cells at bits={self.bits}"
            )

    def path_dtype(self, max_path: int):
        """dtype of stored densities and path sums, for path sums up to ``max_path``."""
        if self.mode == "float32":
            return jnp.float32
        if self.mode == "float64":
            return jnp.float64
        return jnp.int32 if max_path <= INT32_MAX else jnp.int64


def _count(value: int) -> str:
    """An integer for a message: in full up to 15 digits, else as 1.05e+306."""
    return str(value) if abs(value) < 10**15 else f"{float(value):.3g}"
