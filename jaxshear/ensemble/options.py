"""What to record and how to execute a run, as frozen, validated objects beside the
:class:`jaxshear.dynamics.Model` (which fixes the physics and the compiled step):
:class:`Record` (the time grid, snapshots, the final field; in the spirit of diffrax's
``SaveAt``), :class:`Execution` (batch size, chunk, devices, memory budget, progress:
never a result) and :class:`Checkpointing` (when a run saves its state). Each is
validated when made, before anything is traced; a refusal names the field, the value and
the rule. The time grid: docs/model.md ("Time grid").
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from jaxshear.core.checks import check_int


def _int_tuple(name: str, values) -> tuple[int, ...]:
    arr = np.asarray(values).reshape(-1)
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise TypeError(f"{name} must hold integers, got {values!r}")
    return tuple(int(v) for v in arr)


@dataclasses.dataclass(frozen=True)
class Record:
    """What a run records besides its model's observables.

    linear_until, points_per_decade: the time grid (:func:`jaxshear.time_grid`: every step
    up to linear_until, then points_per_decade per decade, and the last step).
    snapshot_steps: steps t at which the field (after t refreshes) is saved.
    snapshot_samples: the sample indices whose snapshots are kept (None: all).
    snapshot_last_refresh: beside each snapshot, the step of each cell's last refresh
    (-1: never refreshed); the model must carry the refresh times (an observable that
    reads them: ``age_distribution`` or ``persistence``).
    final: also return the final field's levels and level sums.
    """

    linear_until: int = 10
    points_per_decade: int = 10
    snapshot_steps: tuple[int, ...] = ()
    snapshot_samples: tuple[int, ...] | None = None
    snapshot_last_refresh: bool = False
    final: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "linear_until", check_int("linear_until", self.linear_until, 0))
        set_(self, "points_per_decade", check_int("points_per_decade", self.points_per_decade, 1))
        steps = _int_tuple("snapshot_steps", self.snapshot_steps)
        set_(self, "snapshot_steps", tuple(sorted(set(steps))))
        if self.snapshot_samples is not None:
            set_(self, "snapshot_samples", _int_tuple("snapshot_samples", self.snapshot_samples))
        if not isinstance(self.final, bool):
            raise TypeError(f"final must be True or False, got {self.final!r}")
        if not isinstance(self.snapshot_last_refresh, bool):
            raise TypeError(
                f"snapshot_last_refresh must be True or False, got {self.snapshot_last_refresh!r}"
            )


@dataclasses.dataclass(frozen=True)
class Execution:
    """How a run executes: none of it changes a result.

    batch_size: samples per compiled batch (None: :func:`jaxshear.ensemble.memory.auto_batch`).
    chunk: steps per compiled chunk of the time loop.
    devices: the JAX devices to split the samples over (None: all of ``jax.devices()``).
    memory_budget: device bytes per device a batch may use (None: no limit); the default
    batch is cut to fit, and a run of which one sample does not fit is refused.
    progress: what reports the steps done: None (``jaxshear.run``: a bar on stderr when
    it is a terminal; ``simulate``: nothing), True or False (a bar or none: ``jaxshear.run``
    only), or a callable, given (steps done, steps in all) after every chunk, in steps of
    batches.
    """

    batch_size: int | None = None
    chunk: int = 256
    devices: tuple | None = None
    memory_budget: float | None = None
    progress: bool | Callable | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.batch_size is not None:
            set_(self, "batch_size", check_int("batch_size", self.batch_size, 1))
        set_(self, "chunk", check_int("chunk", self.chunk, 1))
        if self.devices is not None:
            set_(self, "devices", tuple(self.devices))
            if not self.devices:
                raise ValueError("devices must hold at least one device")
        budget = self.memory_budget
        if budget is not None and (
            isinstance(budget, bool) or not isinstance(budget, int | float) or not budget > 0
        ):
            raise ValueError(f"memory_budget must be a positive number of bytes, got {budget!r}")
        p = self.progress
        if p is not None and not isinstance(p, bool) and not callable(p):
            raise TypeError(f"progress must be True, False, None or a callable, got {p!r}")


@dataclasses.dataclass(frozen=True)
class Checkpointing:
    """When to checkpoint: every ``every_minutes`` minutes (checked after every chunk and
    batch, so at most that much work plus one chunk is lost to a kill), or every
    ``every_chunks`` chunks and every finished batch when that is given; always when a stop
    is asked (a signal, Ctrl-C, ``stop()``)."""

    every_chunks: int | None = None
    every_minutes: float | None = 5.0

    def __post_init__(self) -> None:
        if self.every_chunks is not None:
            object.__setattr__(
                self, "every_chunks", check_int("every_chunks", self.every_chunks, 1)
            )
        m = self.every_minutes
        if m is not None and (isinstance(m, bool) or not isinstance(m, int | float) or m < 0):
            raise ValueError(f"every_minutes must be a number of minutes >= 0, got {m!r}")
