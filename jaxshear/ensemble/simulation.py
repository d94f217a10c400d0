"""The ensemble entry point: :func:`simulate` runs many independent samples of one lattice
size (vmapped, jitted, batched and split over the devices) and returns their observables
as NumPy arrays. The pieces live in :mod:`jaxshear.ensemble.kernels` (compiled batch
kernels and sharding), :mod:`jaxshear.ensemble.hostloop` (the host loop over batches and
chunks), :mod:`jaxshear.ensemble.results` (results and statistics),
:mod:`jaxshear.ensemble.memory` (the memory plan and default batch sizes) and
:mod:`jaxshear.ensemble.statics` (ground states)."""

from __future__ import annotations

from jaxshear.core.checks import short_repr
from jaxshear.dynamics import Model, field_axis
from jaxshear.ensemble.hostloop import Ensemble
from jaxshear.ensemble.kernels import chunk_jaxpr, kernels
from jaxshear.ensemble.keywords import (
    family_of,
    make_model,
)
from jaxshear.ensemble.memory import auto_batch, bytes_per_sample, working_set_bytes
from jaxshear.ensemble.options import Execution, Record
from jaxshear.ensemble.results import EnsembleResult
from jaxshear.ensemble.statics import GroundStates, ground_states

_kernels = kernels  # the name the tests and benchmarks used

__all__ = [
    "Ensemble",
    "EnsembleResult",
    "Execution",
    "GroundStates",
    "Record",
    "auto_batch",
    "bytes_per_sample",
    "chunk_jaxpr",
    "family_of",
    "field_axis",
    "ground_states",
    "kernels",
    "make_model",
    "simulate",
    "working_set_bytes",
]


def simulate(
    model: Model,
    *,
    samples: int = 1,
    steps: int = 0,
    seed: int = 0,
    record: Record | None = None,
    execution: Execution | None = None,
    initial_field=None,
    first_sample: int = 0,
) -> EnsembleResult:
    """Run an ensemble of the shear-band dynamics and return its observables.

    The model, what to record and how to execute are three validated objects:
    ``simulate(model, samples=, steps=, seed=, record=Record(...), execution=Execution(...))``
    with a :class:`Model` (a scene's ``scene.model(N)``, or ``jaxshear.model(lattice,
    disorder, size, **parameters)``), a :class:`jaxshear.Record` and a
    :class:`jaxshear.Execution`.

    Parameters
    ----------
    model : the validated Model: the lattice, size, arithmetic, observables, laws,
        objective and ends, waiting times, temperature and refresh rule.
    samples : number of independent samples, with indices first_sample + 0..samples-1.
    steps : number of refreshes; observables are recorded at grid times 0..steps
        (t = steps measures the final field without refreshing it).
    seed : integer in [0, 2**63); sample i's randomness depends on (seed, i) only.
    record : what to record (time grid, snapshots, final field); default ``Record()``.
    execution : batch size, chunk, devices, memory budget, progress; default
        ``Execution()``. None of it changes a result. On CPU, JAX shows one device unless
        asked for more before it starts: :func:`jaxshear.use_cpu_cores` (the CLI calls
        it).
    initial_field : optional densities in [0, 1), public layout, one field for all
        samples or one per sample (leading axis); each value is mapped to its k-bit bin.
    first_sample : the index of the first sample.
    """
    if not isinstance(model, Model):
        raise TypeError(
            f"simulate takes a Model (jaxshear.model(lattice, disorder, size, ...) or "
            f"scene.model(N)), got {short_repr(model)}"
        )
    record = Record() if record is None else record
    execution = Execution() if execution is None else execution
    for name, value, kind in (("record", record, Record), ("execution", execution, Execution)):
        if not isinstance(value, kind):
            raise TypeError(f"{name} must be a jaxshear {kind.__name__}, got {short_repr(value)}")
    ens = Ensemble(
        model,
        samples=samples,
        steps=steps,
        seed=seed,
        record=record,
        execution=execution,
        initial_field=initial_field,
        first_sample=first_sample,
        keep_states=record.final,
    )
    ens.run()
    return ens.result(return_final=record.final)
