"""Randomness: every draw is a pure function of (seed, sample, purpose, step).

Sample i's key is ``fold_in(key(seed), i)`` with JAX's default threefry2x32
implementation; its initial field is drawn from ``fold_in(sample_key, INIT)`` and the
refresh at step t from ``fold_in(fold_in(sample_key, REFRESH), t)``. Each drawn cell
gets one canonical uint32 word (``jax.random.bits``), from which every arithmetic mode
derives its value (:mod:`jaxshear.arithmetic`). Initial words are drawn in the public
layout's shape (cells outside the tilted lattice get words that are not used), refresh
words one per band cell in column order. A trajectory therefore does not depend on the
number of samples, the batch split, the chunking of time or the device count.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

PRNG_IMPL = "threefry2x32"
INIT = 0
REFRESH = 1
MAX_SEED = 2**63 - 1
MAX_STEP = 2**32 - 1  # fold_in takes 32-bit data


def sample_key(seed, sample):
    """Key of one sample (seed: int64 scalar, sample: int scalar; traceable)."""
    return jax.random.fold_in(jax.random.key(seed, impl=PRNG_IMPL), sample)


def initial_words(key, shape):
    return jax.random.bits(jax.random.fold_in(key, INIT), shape, jnp.uint32)


def refresh_words(key, step, n):
    refresh = jax.random.fold_in(key, REFRESH)
    return jax.random.bits(jax.random.fold_in(refresh, step), (n,), jnp.uint32)
