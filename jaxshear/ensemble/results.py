"""The results of an ensemble: :class:`EnsembleResult` (per-sample values and window
averages on the time grid, snapshots, means and standard errors in sample order) and its
assembly from the batches' records."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from jaxshear.core import rng
from jaxshear.dynamics.observables import to_value


@dataclasses.dataclass(frozen=True)
class EnsembleResult:
    """Observables of an ensemble on the time grid, as NumPy arrays.

    t: (G,) recorded steps. values[name] / window[name]: (S, G, *dims) float64 per sample,
    the value at t and the average over the window (t_{g-1}, t] (NaN where missing: the
    Hamming distance at t = 0); dims are the observable's extra dimensions, if any.
    samples: (S,) sample indices. snapshot_t: (P,) steps of the snapshots; snapshots:
    (Q, P, *public_shape) float64 densities of the Q samples ``snapshot_samples``, NaN off
    the lattice (None if none were asked); last_refresh: beside them, int32, the step of
    each cell's last refresh, -1 for a cell never refreshed and -2 off the lattice (None
    unless asked). final_levels / final_total: the final field as
    integer levels in the public layout (-1 off the lattice) and its level sum, if asked.
    info: what produced the result: the model's description (:meth:`Model.describe`:
    every parameter), the seed and steps, and where it ran.
    """

    t: np.ndarray
    values: dict
    window: dict
    samples: np.ndarray
    snapshot_t: np.ndarray
    snapshot_samples: np.ndarray
    snapshots: np.ndarray | None
    info: dict
    final_levels: np.ndarray | None = None
    final_total: np.ndarray | None = None
    last_refresh: np.ndarray | None = None

    def concatenate(self, others) -> EnsembleResult:
        """This result and ``others`` (later samples of the same ensemble) as one."""
        parts = [self, *others]
        snaps = refreshed = None
        if self.snapshots is not None:
            snaps = np.concatenate([p.snapshots for p in parts])
        if self.last_refresh is not None:
            refreshed = np.concatenate([p.last_refresh for p in parts])
        return dataclasses.replace(
            self,
            values={k: np.concatenate([p.values[k] for p in parts]) for k in self.values},
            window={k: np.concatenate([p.window[k] for p in parts]) for k in self.window},
            samples=np.concatenate([p.samples for p in parts]),
            snapshot_samples=np.concatenate([p.snapshot_samples for p in parts]),
            snapshots=snaps,
            last_refresh=refreshed,
        )

    def mean(self, name: str, window: bool = False) -> np.ndarray:
        """Ensemble mean on the grid (summed over samples in sample order; entries not
        recorded, NaN, are left out)."""
        return _nan_stats((self.window if window else self.values)[name])[0]

    def sem(self, name: str, window: bool = False) -> np.ndarray:
        """Standard error of the ensemble mean (NaN with fewer than two samples)."""
        return _nan_stats((self.window if window else self.values)[name])[1]


def _nan_stats(data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error over samples (axis 0) of the recorded (non-NaN) entries;
    with no NaN this is the plain mean and std(ddof=1) / sqrt(n), summed in sample order."""
    count = np.sum(~np.isnan(data), axis=0)
    total = np.sum(np.where(np.isnan(data), 0.0, data), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = total / count
        dev = np.where(np.isnan(data), 0.0, data - mean)
        var = np.sum(dev * dev, axis=0) / (count - 1)
        sem = np.sqrt(var) / np.sqrt(count)
    mean = np.where(count > 0, mean, np.nan)
    sem = np.where(count > 1, sem, np.nan)
    return mean, sem


def assemble(ens, runs, return_final) -> EnsembleResult:
    """The result of an ensemble (a :class:`jaxshear.ensemble.hostloop.Ensemble`) from its batches'
    runs (None for batches not started)."""
    model, grid, ids = ens.model, ens.grid, ens.ids
    lat = model.lattice
    lengths = np.diff(grid, prepend=-1)
    n = ids.size
    values = {
        o.name: np.full((n, grid.size, *o.shape_of(model)), np.nan) for o in model.observables
    }
    window = {
        o.name: np.full((n, grid.size, *o.shape_of(model)), np.nan) for o in model.observables
    }
    for i, run in enumerate(runs):
        if run is None:
            continue
        start, stop = ens.ranges[i]
        rec = run.tables()
        done = rec.reached
        for o in model.observables:
            raw = rec.value[o.record][: run.keep][:, done]
            sums = rec.window_sums(o.record)[: run.keep][:, done]
            values[o.name][start:stop, done] = to_value(o, raw, 1, model)
            window[o.name][start:stop, done] = to_value(o, sums, lengths[done], model)
    for o in model.observables:
        if o.missing_at_zero:
            values[o.name][:, grid == 0] = np.nan
            window[o.name][:, grid == 0] = np.nan
        if o.at_points:  # computed at the grid points only: no window averages
            window[o.name][:] = np.nan
        if o.first_step is not None:  # entries defined from a step on (waiting times)
            first = np.asarray(o.first_step(model))
            extra = (1,) * first.ndim
            starts = np.concatenate([[0], grid[:-1] + 1]).reshape(-1, *extra)
            values[o.name][:, grid.reshape(-1, *extra) < first] = np.nan
            window[o.name][:, starts < first] = np.nan

    def density(stored):
        return lat.to_public(model.values_of(model.decode(np.asarray(stored))))

    snapshots = last_refresh = None
    if ens.snaps.size:
        shape = (ens.snap_ids.size, ens.snaps.size, *lat.public_shape)
        snapshots = np.full(shape, np.nan)
        if ens.last_refresh:
            last_refresh = np.full(shape, -2, np.int32)
        for run in runs:
            if run is None:
                continue
            mine = np.isin(ens.snap_ids, run.ids_np[: run.keep])
            for j, t in enumerate(ens.snaps.tolist()):
                if t in run.snapshots:
                    snapshots[mine, j] = density(run.snapshots[t])
                if last_refresh is not None and t in run.refresh_snapshots:
                    steps = lat.to_public(run.refresh_snapshots[t], fill=-2)
                    last_refresh[mine, j] = steps.astype(np.int32)
    final_levels = final_total = None
    if return_final:
        final_levels = np.concatenate(
            [lat.to_public(model.decode(r.fields()[: r.keep]), fill=-1) for r in runs]
        ).astype(np.int64)
        if "total" in runs[0].state.carry:
            final_total = np.concatenate(
                [np.asarray(r.state.carry["total"])[: r.keep] for r in runs]
            )
    info = {
        **model.describe(),
        "seed": ens.seed,
        "steps": ens.steps,
        "jax_version": jax.__version__,
        "prng_impl": rng.PRNG_IMPL,
        "backend": jax.default_backend(),
        "devices": len(ens.devices),
        "chunk_calls": sum(r.chunk_calls for r in runs if r is not None),
        "step_reached": min((r.t for r in runs if r is not None), default=0)
        if any(r is None or not r.finished for r in runs)
        else ens.steps,
    }
    return EnsembleResult(
        t=grid,
        values=values,
        window=window,
        samples=ids,
        snapshot_t=ens.snaps,
        snapshot_samples=ens.snap_ids,
        snapshots=snapshots,
        info=info,
        final_levels=final_levels,
        final_total=final_total,
        last_refresh=last_refresh,
    )
