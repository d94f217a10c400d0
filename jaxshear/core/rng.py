"""Randomness: every draw is a pure function of (seed, sample, purpose, step); the key
derivation and the canonical uint32 words. See docs/randomness.md.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

PRNG_IMPL = "threefry2x32"
INIT = 0
REFRESH = 1
THERMAL = 2  # the backward sampling of the Gibbs band
ZONE = 3  # the refresh zone's cells beside the band (jaxshear.dynamics.refresh)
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


def thermal_words(key, step, n):
    """The n words of the Gibbs band's backward sampling at ``step`` (one per column)."""
    thermal = jax.random.fold_in(key, THERMAL)
    return jax.random.bits(jax.random.fold_in(thermal, step), (n,), jnp.uint32)


def zone_words(key, step, position, n):
    """The n words (one per column) of the refresh zone's cells at ``position`` 0, 1, 2,
    ... (compact offsets -1, +1, -2, +2, ... from the band) at ``step``: the same words
    whatever the zone's width."""
    zone = jax.random.fold_in(jax.random.fold_in(key, ZONE), step)
    return jax.random.bits(jax.random.fold_in(zone, position), (n,), jnp.uint32)
