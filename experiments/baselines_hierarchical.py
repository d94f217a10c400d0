"""A numba baseline of the hierarchical lattice's dynamics: the same incremental update as
jaxshear (per sample and step: read the band off the block pyramid, refresh its bonds,
recompute only the blocks above them), written as the plain loops a careful scientist
would write. Benchmark-only: numba is not a dependency of jaxshear.

State of one sample, flat arrays:

- ``cost``: the block costs of every level k = 0..n, level k (shape (s**k, b**k),
  row-major) at offset ``off[k] = sum_{j<k} (b s)**j``; level n is the bond field (the
  field in jaxshear's internal layout), so ``cost[off[n]:]`` is the field.
- ``choice`` (int8): the branch chosen in every block of levels 0..n-1, same offsets.
- ``rows``: the band's block rows Y_k of every level k = 0..n at offset
  ``roff[k] = sum_{j<k} s**j``; Y_n are the rows of its bonds.

Sums are formed in the field's dtype (int32 while a whole path's sum fits, as in
jaxshear); ties go to the smallest branch (jaxshear.core.ties). :func:`check` compares the
bands with ``jaxshear.find_band`` and a whole run, step by step, with
``jaxshear.simulate`` fed the same draws, before anything is timed.
"""

from __future__ import annotations

import numpy as np

BITS = 20


def offsets(n: int, s: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    """(off, roff): level offsets of ``cost``/``choice`` (n + 2 entries, the last one the
    size of ``cost``) and of ``rows`` (n + 2 entries, the last one its size)."""
    off = np.concatenate([[0], np.cumsum([(s * b) ** k for k in range(n + 1)])])
    roff = np.concatenate([[0], np.cumsum([s**k for k in range(n + 1)])])
    return off.astype(np.int64), roff.astype(np.int64)


def make_numba_kernels():
    """Build the numba kernels (imported lazily: numba is a benchmark-only dependency).

    Returns a dict of njit functions: ``recursion(cost, choice, n, s, b, off)`` (every
    block from the bonds), ``band(cost, choice, rows, n, s, b, off, roff)`` (the band's
    block rows; returns its energy), ``step(cost, choice, rows, new, n, s, b, off, roff)``
    (one step: the band, its bonds set to ``new``, the update; returns the band's
    energy), ``run_levels(cost, choice, news, n, s, b)`` (steps with the given draws,
    one row of ``news`` a step; returns the energies), and ``run_serial`` /
    ``run_parallel(costs, choices, steps, bits, seed, n, s, b)`` (a batch, samples one
    after another or over the cores with ``prange``, each drawing its fresh levels
    uniform on [0, 2**bits) from its own splitmix64 stream).
    """
    import numba

    jit = numba.njit(cache=True, boundscheck=False)

    @jit
    def recursion(cost, choice, n, s, b, off):
        for k in range(n - 1, -1, -1):
            wk = b**k
            wc = wk * b
            for x in range(s**k):
                for y in range(wk):
                    base = off[k + 1] + x * s * wc + y * b
                    best = cost[base]
                    for i in range(1, s):
                        best += cost[base + i * wc]
                    ch = 0
                    for beta in range(1, b):
                        t = cost[base + beta]
                        for i in range(1, s):
                            t += cost[base + i * wc + beta]
                        if t < best:
                            best = t
                            ch = beta
                    cost[off[k] + x * wk + y] = best
                    choice[off[k] + x * wk + y] = ch

    @jit
    def band(cost, choice, rows, n, s, b, off, roff):
        rows[0] = 0
        for k in range(n):
            wk = b**k
            for x in range(s**k):
                y = rows[roff[k] + x]
                yy = y * b + choice[off[k] + x * wk + y]
                for i in range(s):
                    rows[roff[k + 1] + x * s + i] = yy
        return cost[0]

    @jit
    def update(cost, choice, rows, n, s, b, off, roff):
        for k in range(n - 1, -1, -1):
            wk = b**k
            wc = wk * b
            for x in range(s**k):
                y = rows[roff[k] + x]
                base = off[k + 1] + x * s * wc + y * b
                best = cost[base]
                for i in range(1, s):
                    best += cost[base + i * wc]
                ch = 0
                for beta in range(1, b):
                    t = cost[base + beta]
                    for i in range(1, s):
                        t += cost[base + i * wc + beta]
                    if t < best:
                        best = t
                        ch = beta
                cost[off[k] + x * wk + y] = best
                choice[off[k] + x * wk + y] = ch

    @jit
    def step(cost, choice, rows, new, n, s, b, off, roff):
        energy = band(cost, choice, rows, n, s, b, off, roff)
        wn = b**n
        for x in range(s**n):
            cost[off[n] + x * wn + rows[roff[n] + x]] = new[x]
        update(cost, choice, rows, n, s, b, off, roff)
        return energy

    @jit
    def run_levels(cost, choice, news, n, s, b):
        off, roff = np.zeros(n + 2, np.int64), np.zeros(n + 2, np.int64)
        for k in range(n + 1):
            off[k + 1] = off[k] + (s * b) ** k
            roff[k + 1] = roff[k] + s**k
        rows = np.empty(roff[n + 1], np.int64)
        energies = np.empty(news.shape[0], cost.dtype)
        for t in range(news.shape[0]):
            energies[t] = step(cost, choice, rows, news[t], n, s, b, off, roff)
        return energies

    @jit
    def run_sample(cost, choice, steps, bits, seed, n, s, b):
        off, roff = np.zeros(n + 2, np.int64), np.zeros(n + 2, np.int64)
        for k in range(n + 1):
            off[k + 1] = off[k] + (s * b) ** k
            roff[k + 1] = roff[k] + s**k
        rows = np.empty(roff[n + 1], np.int64)
        size, wn = s**n, b**n
        state = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15)
        golden = np.uint64(0x9E3779B97F4A7C15)
        shift = np.uint64(64 - bits)
        total = 0
        for _ in range(steps):
            total += band(cost, choice, rows, n, s, b, off, roff)
            for x in range(size):  # splitmix64: one 64-bit word a bond, its top bits
                state += golden
                z = state
                z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
                z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
                z = z ^ (z >> np.uint64(31))
                cost[off[n] + x * wn + rows[roff[n] + x]] = z >> shift
            update(cost, choice, rows, n, s, b, off, roff)
        return total

    @numba.njit(cache=True)
    def run_serial(costs, choices, steps, bits, seed, n, s, b):
        total = 0
        for i in range(costs.shape[0]):
            total += run_sample(costs[i], choices[i], steps, bits, seed + i, n, s, b)
        return total

    @numba.njit(cache=True, parallel=True)
    def run_parallel(costs, choices, steps, bits, seed, n, s, b):
        total = 0
        for i in numba.prange(costs.shape[0]):
            total += run_sample(costs[i], choices[i], steps, bits, seed + i, n, s, b)
        return total

    return {
        "recursion": recursion,
        "band": band,
        "step": step,
        "run_levels": run_levels,
        "run_serial": run_serial,
        "run_parallel": run_parallel,
    }


def pyramid_of(kernels, bonds: np.ndarray, n: int, s: int, b: int):
    """(cost, choice) of one sample's bond field (internal layout (s**n, b**n))."""
    off, _ = offsets(n, s, b)
    cost = np.zeros(off[-1], dtype=bonds.dtype)
    cost[off[n] :] = bonds.ravel()
    choice = np.zeros(off[n], dtype=np.int8)
    kernels["recursion"](cost, choice, n, s, b, off)
    return cost, choice


def batch_of(kernels, bonds: np.ndarray, n: int, s: int, b: int):
    """(costs, choices) of a batch of bond fields (S, s**n, b**n), one row a sample."""
    parts = [pyramid_of(kernels, f, n, s, b) for f in bonds]
    return np.stack([c for c, _ in parts]), np.stack([ch for _, ch in parts])


def check_band(kernels, geometries=((1, 2, 2), (3, 2, 2), (2, 3, 2), (2, 2, 3), (6, 2, 2))):
    """The numba band and energy of random fields (tie-heavy ones too) equal find_band's."""
    import jaxshear

    rng = np.random.default_rng(0)
    for n, s, b in geometries:
        off, roff = offsets(n, s, b)
        for levels in (3, 2**BITS):
            bonds = rng.integers(0, levels, size=(s**n, b**n)).astype(np.int32)
            cost, choice = pyramid_of(kernels, bonds, n, s, b)
            rows = np.empty(roff[-1], np.int64)
            energy = kernels["band"](cost, choice, rows, n, s, b, off, roff)
            ref = jaxshear.find_band(bonds, "hierarchical", "bond", branches=b, segments=s)
            assert np.array_equal(rows[roff[n] :], ref.rows), (
                f"numba band differs from find_band (n={n}, s={s}, b={b})"
            )
            assert energy == ref.energy, f"numba energy differs (n={n}, s={s}, b={b})"


def check_dynamics(kernels, n: int = 4, s: int = 2, b: int = 2, steps: int = 300, seed: int = 3):
    """A run of the numba step fed jaxshear's own draws (initial field and refreshes of
    (seed, sample)) gives jaxshear.simulate's band density at every step and its final
    field, for two samples."""
    import jax
    import jax.numpy as jnp

    import jaxshear
    from jaxshear.core import rng

    size, shape = s**n, (s**n, b**n)
    res = jaxshear.simulate(
        jaxshear.model(
            "hierarchical", "bond", size, branches=b, segments=s, observables=["band_density"]
        ),
        samples=2,
        steps=steps,
        seed=seed,
        record=jaxshear.Record(linear_until=steps, final=True),
    )
    scale = 2.0 ** (BITS + 1)
    for sample in range(2):
        with jax.enable_x64(True):
            key = rng.sample_key(jnp.int64(seed), sample)
            bonds = np.asarray(rng.initial_words(key, shape)).astype(np.int64) >> (32 - BITS)
            news = np.stack(
                [
                    np.asarray(rng.refresh_words(key, jnp.int64(t), size)).astype(np.int64)
                    >> (32 - BITS)
                    for t in range(steps)
                ]
            )
        cost, choice = pyramid_of(kernels, bonds.astype(np.int32), n, s, b)
        energies = kernels["run_levels"](cost, choice, news.astype(np.int32), n, s, b)
        density = (2 * energies.astype(np.float64) + size) / (scale * size)
        assert np.array_equal(density, res.values["band_density"][sample, :steps]), (
            "numba band energies differ from jaxshear.simulate"
        )
        off, _ = offsets(n, s, b)
        final = cost[off[n] :].reshape(shape)
        assert np.array_equal(final, res.final_levels[sample]), (
            "numba final field differs from jaxshear.simulate"
        )


def check(kernels) -> None:
    """Both checks: bands of random fields, and a whole run step by step."""
    check_band(kernels)
    check_dynamics(kernels)
