"""``run(scene)``: the one entry point that scripts, the CLI and the experiments call."""

from __future__ import annotations

import sys

import xarray as xr

from jaxshear.ensemble import simulate
from jaxshear.io import to_dataset, write_netcdf
from jaxshear.scene import Scene


def _progress_bar(total: int, enabled: bool | None):
    """A tqdm bar on stderr (steps per second and ETA); quiet unless stderr is a terminal."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", file=sys.stderr, dynamic_ncols=True, smoothing=0.1)


def run(
    scene: Scene,
    *,
    write: bool = True,
    output=None,
    batch_size: int | None = None,
    chunk: int = 256,
    progress: bool | None = None,
) -> xr.Dataset:
    """Run a scene and return its observables as an xarray Dataset (see :mod:`jaxshear.io`).

    write: write the Dataset to netCDF (atomically) at ``output`` or ``scene.output_path``.
    batch_size, chunk: execution settings (they do not change any result).
    progress: show a progress bar on stderr (default: when stderr is a terminal).
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a jaxshear.Scene, got {type(scene).__name__}")
    batches = [
        -(-s // (batch_size or s)) * steps
        for s, steps in zip(scene.samples, scene.steps_per_size, strict=True)
    ]
    bar = _progress_bar(sum(batches), progress)
    results = {}
    try:
        for n, samples, steps in zip(scene.sizes, scene.samples, scene.steps_per_size, strict=True):
            if bar is not None:
                bar.set_description(f"N={n}")
            results[n] = simulate(
                scene.lattice,
                scene.disorder,
                n,
                samples=samples,
                steps=steps,
                seed=scene.seed,
                arithmetic=scene.arithmetic,
                bits=scene.bits,
                observables=scene.observables,
                snapshot_steps=scene.snapshots.steps_for(n),
                snapshot_samples=scene.snapshots.samples,
                linear_until=scene.grid.linear_until,
                points_per_decade=scene.grid.points_per_decade,
                batch_size=batch_size,
                chunk=chunk,
                progress=None if bar is None else bar.update,
            )
    finally:
        if bar is not None:
            bar.close()
    ds = to_dataset(scene, results)
    if write:
        write_netcdf(ds, output if output is not None else scene.output_path)
    return ds
