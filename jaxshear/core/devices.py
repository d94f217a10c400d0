"""Using every CPU core: one JAX CPU device per core, the samples split over them.

JAX's CPU backend shows a single device unless asked for more before it starts. Call
:func:`use_cpu_cores` (or ``jax.config.update("jax_num_cpu_devices", n)``) before the first
JAX computation; the ``jaxshear`` command line does it for you. Results are bit-identical
for any number of devices: every sample's trajectory depends on (seed, sample) only.
"""

from __future__ import annotations

import os

import jax

# XLA:CPU compiles a whole while loop into one kernel ("small while loop hoisting") only
# below a byte threshold (of the bytes one iteration accesses), 1024 by default; above it,
# every iteration runs as separate kernels with a fixed cost each. jaxshear raises it so
# far that every loop of a chunk is hoisted: the sweep's column scan, the backtrack, and
# (since the refresh is a loop of one-cell updates, not a scatter, which the pass refuses)
# the loop over the steps of the chunk itself, so that a chunk runs as one kernel per
# device. Results are bit-identical with and without it (tests/test_devices.py); the
# measurements: docs/speed.md ("XLA flags jaxshear sets").
SMALL_WHILE_LOOP_OPTION = "xla_cpu_small_while_loop_byte_threshold"
SMALL_WHILE_LOOP_BYTES = 1 << 30


def with_default_xla_flags(flags: str) -> str:
    """XLA_FLAGS ``flags`` with jaxshear's defaults added where they do not set them: the
    small-while-loop threshold joins the user's ``--xla_backend_extra_options`` (or is
    added as one); a threshold the user set is kept."""
    if SMALL_WHILE_LOOP_OPTION in flags:
        return flags
    option = f"{SMALL_WHILE_LOOP_OPTION}={SMALL_WHILE_LOOP_BYTES}"
    parts = flags.split()
    for i, part in enumerate(parts):
        if part.startswith("--xla_backend_extra_options="):
            value = part.split("=", 1)[1]
            parts[i] = f"{part},{option}" if value else f"{part}{option}"
            return " ".join(parts)
    return " ".join([*parts, f"--xla_backend_extra_options={option}"])


def set_default_xla_flags() -> None:
    """Add jaxshear's XLA defaults to the environment's XLA_FLAGS. XLA reads them when JAX
    starts its backends, so this runs when jaxshear is imported; in a process whose JAX
    has already started, it changes nothing."""
    os.environ["XLA_FLAGS"] = with_default_xla_flags(os.environ.get("XLA_FLAGS", ""))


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
