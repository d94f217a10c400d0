"""The ensemble entry point: :func:`simulate` runs many independent samples of one lattice
size (vmapped, jitted, batched and split over the devices) and returns their observables
as NumPy arrays. The pieces live in :mod:`jaxshear.kernels` (compiled batch kernels and
sharding), :mod:`jaxshear.hostloop` (the host loop over batches and chunks),
:mod:`jaxshear.results` (results and statistics), :mod:`jaxshear.memory` (the memory plan
and default batch sizes) and :mod:`jaxshear.statics` (ground states)."""

from __future__ import annotations

from jaxshear.dynamics import Model, field_axis
from jaxshear.hostloop import Ensemble, family_of, make_model
from jaxshear.kernels import chunk_jaxpr, kernels
from jaxshear.memory import auto_batch, bytes_per_sample, working_set_bytes
from jaxshear.observables import DEFAULT
from jaxshear.results import EnsembleResult
from jaxshear.statics import GroundStates, ground_states

_kernels = kernels  # the name the tests and benchmarks used

__all__ = [
    "Ensemble",
    "EnsembleResult",
    "GroundStates",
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
    length: int | None = None,
    width: int | None = None,
    samples: int = 1,
    steps: int = 0,
    seed: int = 0,
    arithmetic: str = "exact",
    bits: int | None = None,
    observables=DEFAULT,
    initial_field=None,
    snapshot_steps=(),
    snapshot_samples=None,
    linear_until: int = 10,
    points_per_decade: int = 10,
    batch_size: int | None = None,
    chunk: int = 256,
    first_sample: int = 0,
    return_final: bool = False,
    progress=None,
    devices=None,
    branches: int = 2,
    segments: int = 2,
    initial=None,
    refresh=None,
    objective: str = "min",
    start_row: int | None = None,
    end_row: int | None = None,
) -> EnsembleResult:
    """Run an ensemble of the shear-band dynamics and return its observables.

    Parameters
    ----------
    lattice, disorder : see :mod:`jaxshear.lattice`; or, as the first argument, a validated
        Model (for example a scene's ``scene.model(N)``), which then holds the lattice,
        size, arithmetic, observables, distributions, objective and ends:
        ``simulate(model, samples=..., steps=..., seed=...)``.
    size : N, meaning L = W = N; or give ``length`` (L) and ``width`` (W).
    samples : number of independent samples, with indices first_sample + 0..samples-1.
    steps : number of refreshes; observables are recorded at grid times 0..steps
        (t = steps measures the final field without refreshing it).
    seed : integer in [0, 2**63); sample i's randomness depends on (seed, i) only.
    arithmetic, bits : see :mod:`jaxshear.arithmetic` (default exact, 20 bits).
    observables : subset of ``jaxshear.OBSERVABLES``; only these are computed.
    initial_field : optional densities in [0, 1), public layout, one field for all
        samples or one per sample (leading axis); each value is mapped to its k-bit bin.
    snapshot_steps : steps t at which the field (after t refreshes) is saved.
    snapshot_samples : sample indices whose snapshots are kept (default: all).
    linear_until, points_per_decade : the time grid (:func:`jaxshear.time_grid`).
    batch_size : samples per compiled batch (default: :func:`auto_batch`, a working set
        of about 4 MiB per device (CACHE_TARGET), or at least MIN_COLUMN_WORK sites per
        column kernel).
    chunk : steps per compiled chunk of the time loop.
    return_final : also return the final field's levels and level sums.
    progress : optional callable, called with the number of steps each chunk advanced.
    devices : JAX devices to split the samples over (default: all of ``jax.devices()``).
        On CPU, JAX shows one device unless asked for more before it starts:
        :func:`jaxshear.use_cpu_cores` (the CLI calls it). Results do not depend on the
        devices.
    branches, segments : b and s of the hierarchical lattice (size N = s**n, width b**n;
        give ``size`` N, the width follows).
    initial, refresh : distributions of the initial and the fresh densities (refresh
        defaults to initial): a name, a
        dict {"family": name, **parameters} or a :class:`jaxshear.distributions.Family`
        (default uniform on [0, 1)).
    objective : "min" (the model) or "max" (the band maximises the summed density).
    start_row, end_row : fixed ends of the band (point-to-line: start_row; point-to-point:
        both; default free).
    """
    keywords = {
        "disorder": disorder,
        "size": size,
        "length": length,
        "width": width,
        "arithmetic": arithmetic,
        "bits": bits,
        "observables": observables,
        "branches": branches,
        "segments": segments,
        "initial": initial,
        "refresh": refresh,
        "objective": objective,
        "start_row": start_row,
        "end_row": end_row,
    }
    model = _model_argument(lattice, **keywords)
    if model is None:
        model = make_model(lattice, **keywords)
    ens = Ensemble(
        model=model,
        samples=samples,
        steps=steps,
        seed=seed,
        initial_field=initial_field,
        snapshot_steps=snapshot_steps,
        snapshot_samples=snapshot_samples,
        linear_until=linear_until,
        points_per_decade=points_per_decade,
        batch_size=batch_size,
        chunk=chunk,
        first_sample=first_sample,
        devices=devices,
        keep_states=return_final,
    )
    ens.run(progress=progress)
    return ens.result(return_final=return_final)


_MODEL_DEFAULTS = {
    "disorder": "site",
    "size": None,
    "length": None,
    "width": None,
    "arithmetic": "exact",
    "bits": None,
    "observables": DEFAULT,
    "branches": 2,
    "segments": 2,
    "initial": None,
    "refresh": None,
    "objective": "min",
    "start_row": None,
    "end_row": None,
}


def _model_argument(first, **given) -> Model | None:
    """The Model when ``simulate`` is called as ``simulate(model, samples=..., ...)`` (the
    model's own parameters then may not be given again as keywords); None otherwise."""
    if not isinstance(first, Model):
        return None
    clash = sorted(
        k for k, v in given.items() if v is not _MODEL_DEFAULTS[k] and v != _MODEL_DEFAULTS[k]
    )
    if clash:
        raise TypeError(
            f"simulate(model, ...) takes the model's parameters from the model: remove "
            f"{', '.join(clash)}"
        )
    return first
