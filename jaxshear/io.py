"""xarray Datasets and netCDF files: the schema, provenance, atomic writes, reading back.

Schema of a result (one Dataset for all sizes of a scene):

dimensions ``size`` (the scene's sizes N), ``sample`` (0 .. the largest sample count - 1)
and ``t`` (the union of the sizes' recording steps). For every observable NAME:

- ``NAME`` (size, t): ensemble mean; ``NAME_sem`` (size, t): its standard error;
- ``NAME_per_sample`` (size, sample, t): the value of every sample;
- ``NAME_window``, ``NAME_window_sem``, ``NAME_window_per_sample``: the same for the
  average over the steps since the previous grid point.

Entries that a size did not record (t beyond its run, samples beyond its count, the
Hamming distance at t = 0) are NaN. Coordinates: ``size``, ``t`` (steps), ``sample`` (global sample
indices), ``t_over_N`` (size, t); variables ``n_samples``, ``first_sample`` and ``steps``
(size). Snapshots of size N are ``snapshots_N{N}`` with dimensions
(``snapshot_sample_N{N}``, ``snapshot_t_N{N}``, ``x_N{N}``, ``y_N{N}``), plus
``bond_step`` for bond fields (the public layouts of :mod:`jaxshear.lattice`; NaN off
the tilted lattice). A partial result (a run in progress or stopped) has the attribute
``partial = 1`` and ``step_reached``; entries not yet recorded are NaN and the ensemble
statistics at each t use the samples recorded there.
"""

from __future__ import annotations

import datetime
import functools
import os
import subprocess
import tempfile
from pathlib import Path

import jax
import jaxlib
import numpy as np
import xarray as xr

from jaxshear import __version__, rng
from jaxshear.lattice import STEPS
from jaxshear.observables import OBSERVABLES
from jaxshear.scene import Scene

PAPER = "J. Torok, S. Krishnamurthy, J. Kertesz and S. Roux, Phys. Rev. Lett. 84, 3851 (2000)"
FORMAT_VERSION = 1


@functools.cache
def git_commit() -> str:
    """Commit of the jaxshear source tree, with '-dirty' if modified; 'unknown' if none."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--", "."],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def provenance(scene: Scene) -> dict:
    """Global attributes: CF conventions and what produced the result."""
    created = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {
        "Conventions": "CF-1.10",
        "title": f"jaxshear shear-band ensemble: scene {scene.name!r}",
        "source": f"jaxshear {__version__} (JAX {jax.__version__})",
        "history": f"{created}: jaxshear run of scene {scene.name!r}",
        "references": PAPER,
        "comment": (
            "t counts band refreshes; observables at t are measured on the band of "
            "the field after t refreshes, before its refresh"
        ),
        "jaxshear_version": __version__,
        "jaxshear_format_version": FORMAT_VERSION,
        "git_commit": git_commit(),
        "jax_version": jax.__version__,
        "jaxlib_version": jaxlib.__version__,
        "backend": jax.default_backend(),
        "device_count": jax.device_count(),
        "prng_impl": rng.PRNG_IMPL,
        "seed": str(scene.seed),
        "scene": scene.to_toml(),
        "created": created,
        "partial": 0,
    }


def _attrs(name: str, kind: str) -> dict:
    obs = OBSERVABLES[name]
    long = obs.long_name
    if "window" in kind:
        long = f"average since the previous grid point of the {long}"
    if kind.endswith("sem"):
        long = f"standard error of the ensemble mean of the {long}"
    elif kind.endswith("per_sample"):
        long = f"{long}, per sample"
    else:
        long = f"ensemble mean of the {long}"
    return {"long_name": long, "units": obs.units, "paper": obs.paper}


def _float32_exact(scene: Scene) -> bool:
    bits = scene.arithmetic_mode.bits
    top = max(scene.initial.max_level(bits), scene.refresh.max_level(bits))
    return 2 * top + 1 < 2**24


def _derived(scene: Scene, data: dict) -> dict:
    """Observables measured from the distribution and the objective, not from uniform [0, 1)
    and minimisation: ``mean_density_deficit`` = sup - <rho> (min) or <rho> - inf (max), the
    distance of <rho> from where it tends (Fig. 2 plots 1 - <rho>); ``band_density_excess``
    = mean - rho_SB (min) or rho_SB - mean (max), with the refresh law's mean (Fig. 3b plots
    0.5 - rho_SB). Their standard errors are those of the observables."""
    out = {}
    lo, hi = scene.refresh.bounds()
    mean = scene.refresh.mean(scene.arithmetic_mode.bits)
    sign = 1.0 if scene.objective == "min" else -1.0
    limit = hi if sign > 0 else lo
    for name, ref, new, long in (
        (
            "mean_density",
            limit,
            "mean_density_deficit",
            f"distance of the mean density off the band from its limit {limit:g} (the "
            "support's sup when minimising, inf when maximising)",
        ),
        (
            "band_density",
            mean,
            "band_density_excess",
            f"mean of the law ({mean:g}) minus the band's mean density (negated when maximising)",
        ),
    ):
        if name not in data:
            continue
        dims, values, attrs = data[name]
        out[new] = (
            dims,
            sign * (ref - values),
            {"long_name": long, "units": attrs["units"], "paper": attrs["paper"]},
        )
        dims, values, attrs = data[f"{name}_sem"]
        out[f"{new}_sem"] = (
            dims,
            values,
            {"long_name": f"standard error of {new}", "units": attrs["units"]},
        )
    return out


def to_dataset(scene: Scene, results: dict, extra_attrs: dict | None = None) -> xr.Dataset:
    """Gather the per-size :class:`EnsembleResult` objects of a scene into one Dataset
    (the sizes present in ``results``, in the scene's order)."""
    sizes = [n for n in scene.sizes if n in results]
    t = np.unique(np.concatenate([results[n].t for n in sizes]))
    sample_ids = np.unique(np.concatenate([results[n].samples for n in sizes]))
    data = {}
    for name in scene.observables:
        for kind, window in (("", False), ("_window", True)):
            mean = np.full((len(sizes), t.size), np.nan)
            sem = np.full((len(sizes), t.size), np.nan)
            per = np.full((len(sizes), sample_ids.size, t.size), np.nan)
            for i, n in enumerate(sizes):
                r = results[n]
                where = np.searchsorted(t, r.t)
                rows = np.searchsorted(sample_ids, r.samples)
                mean[i, where] = r.mean(name, window)
                sem[i, where] = r.sem(name, window)
                per[i, rows[:, None], where[None, :]] = (r.window if window else r.values)[name]
            data[f"{name}{kind}"] = (("size", "t"), mean, _attrs(name, kind))
            data[f"{name}{kind}_sem"] = (("size", "t"), sem, _attrs(name, f"{kind}_sem"))
            data[f"{name}{kind}_per_sample"] = (
                ("size", "sample", "t"),
                per,
                _attrs(name, f"{kind}_per_sample"),
            )
    data.update(_derived(scene, data))
    data["n_samples"] = (
        "size",
        np.array([results[n].samples.size for n in sizes]),
        {"long_name": "number of samples", "units": "1"},
    )
    data["first_sample"] = (
        "size",
        np.array([int(results[n].samples[0]) for n in sizes]),
        {"long_name": "index of the first sample", "units": "1"},
    )
    data["steps"] = (
        "size",
        np.array([int(results[n].info["steps"]) for n in sizes]),
        {"long_name": "number of time steps run", "units": "1"},
    )
    coords = {
        "size": ("size", np.array(sizes), {"long_name": "linear size N (L = W = N)", "units": "1"}),
        "t": ("t", t, {"long_name": "time step: band refreshes so far", "units": "1"}),
        "sample": ("sample", sample_ids, {"long_name": "sample index", "units": "1"}),
        "t_over_N": (
            ("size", "t"),
            t[None, :] / np.array(sizes)[:, None],
            {"long_name": "time in units of the linear size, t / N", "units": "1"},
        ),
    }
    ds = xr.Dataset(data, coords=coords)
    for n in sizes:
        r = results[n]
        if r.snapshots is None:
            continue
        dims = [f"snapshot_sample_N{n}", f"snapshot_t_N{n}", f"x_N{n}", f"y_N{n}"]
        snap_coords = {
            dims[0]: (
                dims[0],
                r.snapshot_samples,
                {"long_name": f"sample index of the snapshot (size {n})", "units": "1"},
            ),
            dims[1]: (
                dims[1],
                r.snapshot_t,
                {"long_name": f"time step of the snapshot (size {n})", "units": "1"},
            ),
            dims[2]: (
                dims[2],
                np.arange(r.snapshots.shape[2]),
                {"long_name": "column x (bond: its left site)", "units": "1"},
            ),
            dims[3]: (
                dims[3],
                np.arange(r.snapshots.shape[3]),
                {"long_name": "row y", "units": "1"},
            ),
        }
        if scene.disorder == "bond" and scene.lattice != "hierarchical":
            dims.append("bond_step")
            snap_coords["bond_step"] = (
                "bond_step",
                np.array(STEPS[scene.lattice]),
                {"long_name": "y-increment of the bond", "units": "1"},
            )
        ds[f"snapshots_N{n}"] = xr.DataArray(
            r.snapshots.astype(np.float32 if _float32_exact(scene) else np.float64),
            dims=dims,
            coords=snap_coords,
            attrs={
                "long_name": f"density field after t refreshes (size {n}); NaN off the lattice",
                "units": "1",
            },
        )
    ds.attrs.update(provenance(scene))
    if extra_attrs:
        ds.attrs.update(extra_attrs)
    return ds


def from_dataset(ds: xr.Dataset, scene: Scene, n: int):
    """The :class:`EnsembleResult` of size n held in a Dataset (None if it holds none)."""
    from jaxshear.ensemble import EnsembleResult

    if n not in ds["size"].values:
        return None
    sel = ds.sel(size=n)
    first, count = int(sel["first_sample"]), int(sel["n_samples"])
    ids = np.arange(first, first + count)
    grid = scene.time_grid(n)
    values, window = {}, {}
    for name in scene.observables:
        values[name] = sel[f"{name}_per_sample"].sel(sample=ids, t=grid).values
        window[name] = sel[f"{name}_window_per_sample"].sel(sample=ids, t=grid).values
    snaps = ds.get(f"snapshots_N{n}")
    return EnsembleResult(
        t=grid,
        values=values,
        window=window,
        samples=ids,
        snapshot_t=np.asarray(snaps[f"snapshot_t_N{n}"])
        if snaps is not None
        else np.zeros(0, np.int64),
        snapshot_samples=np.asarray(snaps[f"snapshot_sample_N{n}"])
        if snaps is not None
        else ids[:0],
        snapshots=None if snaps is None else snaps.values.astype(np.float64),
        info={"steps": int(sel["steps"])},
    )


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_netcdf(ds: xr.Dataset, path: str | Path) -> Path:
    """Write atomically: a temporary file in the same folder, fsync, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    encoding = {
        v: {"zlib": True, "complevel": 4, "shuffle": True}
        for v in ds.data_vars
        if np.issubdtype(ds[v].dtype, np.floating)
    }
    try:
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=encoding)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:  # make the rename durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass
    return path


def open_result(path: str | Path) -> xr.Dataset:
    """Read a jaxshear netCDF file into memory (the file is closed afterwards)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"result file {str(path)!r} does not exist")
    with xr.open_dataset(path, engine="netcdf4") as ds:
        ds = ds.load()
    if "scene" not in ds.attrs:
        raise ValueError(f"{str(path)!r} is not a jaxshear result (no 'scene' attribute)")
    return ds


def scene_of(ds: xr.Dataset) -> Scene:
    """The scene that produced a Dataset (from its ``scene`` attribute)."""
    return Scene.from_toml_string(ds.attrs["scene"])
