"""Last-passage percolation through the engine: the point-to-point (and point-to-line)
embedding of exponential or geometric LPP on the tilted lattice, and the moments with
their errors by which its Tracy-Widom limits are checked (tests/test_kpz.py and
experiments/kpz/validate.py)."""

from __future__ import annotations

import numpy as np


def lpp_energies(n: int, samples: int, seed: int, initial, end_row=0, bits: int = 16):
    """Last-passage times G(n, n) of ``samples`` independent fields: the maximal path of
    the tilted site lattice of length 2n - 1 from row 0 to ``end_row`` (0: point to
    point; None: point to line), on a width 4n + 4 that no path can wrap around.
    ``initial``: the field's distribution (e.g. {"family": "exponential"})."""
    from jaxshear.ensemble.simulation import ground_states

    g = ground_states(
        "tilted",
        "site",
        length=2 * n - 1,
        width=4 * n + 4,
        samples=samples,
        seed=seed,
        initial=initial,
        objective="max",
        start_row=0,
        end_row=end_row,
        bits=bits,
    )
    return g.energy


def moments(x):
    """Mean, its standard error, variance, its standard error (from the fourth central
    moment) of a sample."""
    x = np.asarray(x, dtype=float)
    n, m, v = x.size, x.mean(), x.var(ddof=1)
    m4 = np.mean((x - m) ** 4)
    return m, np.sqrt(v / n), v, np.sqrt(max(m4 - v**2 * (n - 3) / (n - 1), 0) / n)
