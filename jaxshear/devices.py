"""Using every CPU core: one JAX CPU device per core, the samples split over them.

JAX's CPU backend shows a single device unless asked for more before it starts. Call
:func:`use_cpu_cores` (or ``jax.config.update("jax_num_cpu_devices", n)``) before the first
JAX computation; the ``jaxshear`` command line does it for you. Results are bit-identical
for any number of devices: every sample's trajectory depends on (seed, sample) only.
"""

from __future__ import annotations

import os

import jax


def cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def use_cpu_cores(n: int | None = None) -> int:
    """Ask JAX for ``n`` CPU devices (default: one per core); returns the number asked.

    Must run before JAX initialises its backends. Leaves an explicit user setting
    (``jax_num_cpu_devices`` or ``--xla_force_host_platform_device_count`` in XLA_FLAGS)
    alone, and raises RuntimeError if JAX has already started with another count.
    """
    n = cores() if n is None else n
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return n
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except RuntimeError:  # JAX has started: fine if it already has n CPU devices
        have = len(jax.devices("cpu"))
        if have != n:
            raise RuntimeError(
                f"JAX already started with {have} CPU device(s); call use_cpu_cores({n}) "
                "before the first JAX computation"
            ) from None
    return n
