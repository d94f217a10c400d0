"""xarray Datasets: a scene's results as one Dataset (:func:`to_dataset`) and back
(:func:`from_dataset`), and the scene of a Dataset (:func:`scene_of`); the files:
:mod:`jaxshear.files.netcdf` (atomic writes, reading back), the format-1 conversion:
:mod:`jaxshear.files.upgrade`. The schema (every dimension,
variable and attribute, format 2 and format 1): docs/output-format.md; the global
attributes and provenance: :mod:`jaxshear.files.provenance`.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from jaxshear.core.lattice import STEPS
from jaxshear.dynamics.observables import OBSERVABLES
from jaxshear.files.provenance import (
    _short,
    provenance,
)
from jaxshear.files.scene import Scene

T_FILL = -1  # t after a size's last grid point (the _FillValue of t)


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
    """The variables derived from the observables' means (each observable's ``derived``
    entries in :mod:`jaxshear.dynamics.observables`): ``mean_density_deficit`` = sup - <rho> (min)
    or <rho> - inf (max), the distance of <rho> from where it tends (Fig. 2 plots
    1 - <rho>); ``band_density_excess`` = mean - rho_SB (min) or rho_SB - mean (max), with
    the refresh law's mean (Fig. 3b plots 0.5 - rho_SB). Their standard errors are those of
    the observables."""
    out = {}
    bits = scene.arithmetic_mode.bits
    for name in scene.observables:
        for d in OBSERVABLES[name].derived:
            ref, sign = d.reference(scene.refresh, scene.objective, bits)
            dims, values, attrs = data[name]
            out[d.name] = (
                dims,
                sign * (ref - values),
                {"long_name": d.long_name(ref), "units": attrs["units"], "paper": attrs["paper"]},
            )
            dims, values, attrs = data[f"{name}_sem"]
            out[f"{d.name}_sem"] = (
                dims,
                values,
                {"long_name": f"standard error of {d.name}", "units": attrs["units"]},
            )
    return out


def _size_long_name(scene: Scene) -> str:
    if scene.lattice == "hierarchical":
        return (
            f"size N = {scene.segments}**n: bonds on a spanning path of the lattice of n "
            "generations (its columns)"
        )
    return "linear size N: columns L and rows W of the lattice (L = W = N)"


def to_dataset(scene: Scene, results: dict, extra_attrs: dict | None = None) -> xr.Dataset:
    """Gather the per-size :class:`EnsembleResult` objects of a scene into one Dataset
    (the sizes present in ``results``, in the scene's order; the schema is in this
    module's docstring)."""
    sizes = [n for n in scene.sizes if n in results]
    grids = [np.asarray(results[n].t, dtype=np.int64) for n in sizes]
    points = max(g.size for g in grids)
    t = np.full((len(sizes), points), T_FILL, dtype=np.int64)
    for i, g in enumerate(grids):
        t[i, : g.size] = g
    sample_ids = np.unique(np.concatenate([results[n].samples for n in sizes]))
    data, extra = {}, {}
    for name in scene.observables:
        obs = OBSERVABLES[name]
        model_dims = obs.dims_of(scene.model(sizes[0]))  # the same for every size
        dims, shape = tuple(d.name for d in model_dims), obs.shape_of(scene.model(sizes[0]))
        for d in model_dims:
            extra[d.name] = (
                d.name,
                np.asarray(d.values),
                {"long_name": d.long_name, "units": d.units},
            )
        for kind, window in (("", False), ("_window", True)):
            mean = np.full((len(sizes), points, *shape), np.nan)
            sem = np.full((len(sizes), points, *shape), np.nan)
            per = np.full((len(sizes), sample_ids.size, points, *shape), np.nan)
            for i, n in enumerate(sizes):
                r = results[n]
                g = grids[i].size
                rows = np.searchsorted(sample_ids, r.samples)
                mean[i, :g] = r.mean(name, window)
                sem[i, :g] = r.sem(name, window)
                per[i, rows, :g] = (r.window if window else r.values)[name]
            data[f"{name}{kind}"] = (("size", "point", *dims), mean, _attrs(name, kind))
            data[f"{name}{kind}_sem"] = (
                ("size", "point", *dims),
                sem,
                _attrs(name, f"{kind}_sem"),
            )
            data[f"{name}{kind}_per_sample"] = (
                ("size", "sample", "point", *dims),
                per,
                _attrs(name, f"{kind}_per_sample"),
            )
    data.update(_derived(scene, data))
    if any(OBSERVABLES[name].waiting_times for name in scene.observables):
        data["waiting_time_steps"] = (
            ("size", "waiting_time"),
            np.array([scene.model(n).waiting_times for n in sizes], dtype=np.int64),
            {"long_name": "waiting time t_w of the two-time observables, in steps", "units": "1"},
        )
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
    n_col = np.array(sizes)[:, None]
    coords = {
        "size": ("size", np.array(sizes), {"long_name": _size_long_name(scene), "units": "1"}),
        "t": (
            ("size", "point"),
            t,
            {
                "long_name": (
                    f"time step: band refreshes so far ({T_FILL} after the size's last grid point)"
                ),
                "units": "1",
                "_FillValue": np.int64(T_FILL),
            },
        ),
        "sample": ("sample", sample_ids, {"long_name": "sample index", "units": "1"}),
        **extra,
        "t_over_N": (
            ("size", "point"),
            np.where(t >= 0, t / n_col, np.nan),
            {
                "long_name": (
                    "time in units of the size, t / N (NaN after the size's last grid point)"
                ),
                "units": "1",
            },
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
                {"long_name": "y-increment of the bond, in rows", "units": "1"},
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
        if r.last_refresh is not None:
            ds[f"last_refresh_N{n}"] = xr.DataArray(
                r.last_refresh.astype(np.int32),
                dims=dims,
                coords=snap_coords,
                attrs={
                    "long_name": f"step of each cell's last refresh at the snapshot's t (size "
                    f"{n}): the refreshes of steps 0..t-1; -1 never refreshed, -2 off the lattice",
                    "units": "1",
                },
            )
    ds.attrs.update(provenance(scene))
    if extra_attrs:
        ds.attrs.update(extra_attrs)
    return ds


def series(ds: xr.Dataset, size: int) -> xr.Dataset:
    """The Dataset of one size without its padding: its own grid points only (``t`` >= 0).
    ``series(ds, N).swap_dims(point="t")`` indexes it by step."""
    if size not in ds["size"].values:
        raise ValueError(
            f"size must be one of the result's sizes {ds['size'].values.tolist()}, "
            f"got {_short(size)}"
        )
    one = ds.sel(size=size)
    return one.isel(point=np.flatnonzero(one["t"].values >= 0))


def from_dataset(ds: xr.Dataset, scene: Scene, n: int):
    """The :class:`EnsembleResult` of size n held in a Dataset (None if it holds none)."""
    if n not in ds["size"].values:
        return None
    sel = ds.sel(size=n)
    first, count = int(sel["first_sample"]), int(sel["n_samples"])
    ids = np.arange(first, first + count)
    grid = scene.time_grid(n)
    t = sel["t"].values  # int64 with T_FILL, or float with NaN if CF-decoded by xarray
    pad = t[grid.size :]
    if not (
        t.size >= grid.size
        and np.array_equal(t[: grid.size], grid)
        and np.all((pad == T_FILL) | np.isnan(pad))
    ):
        raise ValueError(
            f"t of size {n} must be the scene's time grid {_short(grid.tolist())} padded "
            f"with {T_FILL}, got {_short(t.tolist())}"
        )
    points = slice(0, grid.size)
    values, window = {}, {}
    for name in scene.observables:
        values[name] = sel[f"{name}_per_sample"].sel(sample=ids).isel(point=points).values
        window[name] = sel[f"{name}_window_per_sample"].sel(sample=ids).isel(point=points).values
    return _result(ds, n, grid, values, window, ids, int(sel["steps"]))


def _result(ds, n, grid, values, window, ids, steps):
    from jaxshear.ensemble.results import EnsembleResult

    snaps = ds.get(f"snapshots_N{n}")
    refreshed = ds.get(f"last_refresh_N{n}")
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
        info={"steps": steps},
        last_refresh=None if refreshed is None else refreshed.values.astype(np.int32),
    )


def scene_of(ds: xr.Dataset) -> Scene:
    """The scene that produced a Dataset (from its ``scene`` attribute)."""
    return Scene.from_toml_string(ds.attrs["scene"])
