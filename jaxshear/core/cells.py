"""Writes of distinct cells of an array without a scatter.

XLA:CPU compiles a while loop into one kernel ("small while loop hoisting",
:mod:`jaxshear.core.devices`) only if the loop holds no scatter; with the refresh written as a
scatter, the loop over the steps of a chunk ran every step as some forty separate kernels,
each with a fixed cost. :func:`write` is a loop of one-element dynamic_update_slice
instead, which XLA runs in place (its own overhead is a few nanoseconds per element).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def write(array: jax.Array, index: tuple, values: jax.Array) -> jax.Array:
    """``array.at[index].set(values)`` for distinct positions (``index``: one integer
    array per axis of ``array``, each of the shape of ``values``), one element at a time.
    The positions are distinct, so the order of the writes does not matter: the result is
    the scatter's, bit for bit."""
    where = [jnp.ravel(i).astype(jnp.int32) for i in index]
    flat = jnp.ravel(values).astype(array.dtype)
    one = (1,) * array.ndim

    def put(c, out):
        return jax.lax.dynamic_update_slice(out, flat[c].reshape(one), [i[c] for i in where])

    return jax.lax.fori_loop(0, flat.shape[0], put, array)
