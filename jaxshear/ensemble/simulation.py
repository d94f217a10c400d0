"""The ensemble entry point: :func:`simulate` runs many independent samples of one lattice
size (vmapped, jitted, batched and split over the devices) and returns their observables
as NumPy arrays. The pieces live in :mod:`jaxshear.ensemble.kernels` (compiled batch
kernels and sharding), :mod:`jaxshear.ensemble.hostloop` (the host loop over batches and
chunks), :mod:`jaxshear.ensemble.results` (results and statistics),
:mod:`jaxshear.ensemble.memory` (the memory plan and default batch sizes) and
:mod:`jaxshear.ensemble.statics` (ground states)."""

from __future__ import annotations

from jaxshear.dynamics import Model, field_axis
from jaxshear.ensemble.hostloop import Ensemble
from jaxshear.ensemble.kernels import chunk_jaxpr, kernels
from jaxshear.ensemble.keywords import (
    MODEL_KEYS,
    check_keywords,
    family_of,
    make_model,
    refuse_both,
    settings_of,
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
    lattice: str | Model = "square",
    disorder: str = "site",
    size: int | None = None,
    *,
    samples: int = 1,
    steps: int = 0,
    seed: int = 0,
    record: Record | None = None,
    execution: Execution | None = None,
    initial_field=None,
    first_sample: int = 0,
    **keywords,
) -> EnsembleResult:
    """Run an ensemble of the shear-band dynamics and return its observables.

    The model, what to record and how to execute are three validated objects:
    ``simulate(model, samples=, steps=, seed=, record=Record(...), execution=Execution(...))``
    with a :class:`Model` (for example a scene's ``scene.model(N)``), a
    :class:`jaxshear.Record` and a :class:`jaxshear.Execution`. The keyword form builds
    them from keywords: ``simulate("square", "site", 64, samples=..., steps=..., ...)``.

    Parameters
    ----------
    lattice, disorder, size : the lattice (see :mod:`jaxshear.core.lattice`; size N means
        L = W = N), or as the first argument a validated Model, which then holds the
        lattice, size, arithmetic, observables, distributions, objective and ends.
    samples : number of independent samples, with indices first_sample + 0..samples-1.
    steps : number of refreshes; observables are recorded at grid times 0..steps
        (t = steps measures the final field without refreshing it).
    seed : integer in [0, 2**63); sample i's randomness depends on (seed, i) only.
    record : what to record (time grid, snapshots, final field); default ``Record()``.
    execution : batch size, chunk, devices, memory budget, progress; default
        ``Execution()``. None of it changes a result.
    initial_field : optional densities in [0, 1), public layout, one field for all
        samples or one per sample (leading axis); each value is mapped to its k-bit bin.
    first_sample : the index of the first sample.

    Keywords of the keyword form (instead of a Model, a Record and an Execution):

    - the model: every keyword of :func:`jaxshear.model` after the size (``length``,
      ``width``, ``arithmetic``, ``bits``, ``observables``, ... ``temperature``,
      ``refresh_width``: the list is its signature, ``MODEL_KEYS``);
    - the record: ``linear_until``, ``points_per_decade``, ``snapshot_steps``,
      ``snapshot_samples``, ``return_final`` (the Record's ``final``);
    - the execution: ``batch_size``, ``chunk``, ``devices``, ``progress``,
      ``memory_budget``. On CPU, JAX shows one device unless asked for more before it
      starts: :func:`jaxshear.use_cpu_cores` (the CLI calls it).
    """
    check_keywords("simulate", keywords)
    model_kw = {k: v for k, v in keywords.items() if k in MODEL_KEYS}
    if isinstance(lattice, Model):
        given = {"disorder": disorder, "size": size, **model_kw}
        refuse_both("the model", "simulate(model, ...)", given)
        model = lattice
    else:
        model = make_model(lattice, disorder, size, **model_kw)
    record = settings_of(Record, record, "record", keywords)
    execution = settings_of(Execution, execution, "execution", keywords)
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
