"""xarray Datasets and netCDF files: a scene's results as one Dataset
(:func:`to_dataset`) and back (:func:`from_dataset`), the format-1 conversion
(:func:`upgrade`, :func:`migrate_file`), atomic writes (:func:`write_netcdf`) and
reading back (:func:`open_result`, :func:`scene_of`). The schema (every dimension,
variable and attribute, format 2 and format 1): docs/output-format.md; the global
attributes and provenance: :mod:`jaxshear.files.provenance`.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from jaxshear._version import __version__
from jaxshear.core.lattice import STEPS
from jaxshear.dynamics.observables import OBSERVABLES
from jaxshear.files.provenance import (
    CONVENTIONS,
    FORMAT_VERSION,
    _now,
    _short,
    description,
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
    )


# --- format 1 -----------------------------------------------------------------------


def _from_format1(ds: xr.Dataset, scene: Scene, n: int):
    """The EnsembleResult of size n of a format-1 Dataset (one union ``t`` dimension)."""
    sel = ds.sel(size=n)
    first, count = int(sel["first_sample"]), int(sel["n_samples"])
    ids = np.arange(first, first + count)
    grid = scene.time_grid(n)
    missing = np.setdiff1d(grid, ds["t"].values)
    if missing.size:
        raise ValueError(
            f"t of the format-1 file must hold size {n}'s time grid, but lacks "
            f"{_short(missing.tolist())}"
        )
    values, window = {}, {}
    for name in scene.observables:
        values[name] = sel[f"{name}_per_sample"].sel(sample=ids, t=grid).values
        window[name] = sel[f"{name}_window_per_sample"].sel(sample=ids, t=grid).values
    return _result(ds, n, grid, values, window, ids, int(sel["steps"]))


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shapes, dtypes and values bit for bit, NaN where NaN (any NaN payload)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if np.issubdtype(a.dtype, np.floating):
        nan = np.isnan(a)
        if not np.array_equal(nan, np.isnan(b)):
            return False
        return a[~nan].tobytes() == b[~nan].tobytes()
    return np.array_equal(a, b)


def check_upgrade(old: xr.Dataset, new: xr.Dataset) -> int:
    """Check that the format-2 Dataset ``new`` holds every value of the format-1 Dataset
    ``old`` at the same (size, t, sample), bit for bit, and that everything of ``old`` left
    out (a size's entries at the other sizes' steps) is NaN (``t_over_N`` apart: format 1
    held t / N there); its padding must be NaN.
    Variables without ``t`` must be equal as they are. Returns the number of values
    compared; raises ValueError naming the first variable that differs."""

    def fail(var, rule):
        raise ValueError(f"format-1 conversion: {var} {rule}")

    for dim in ("size", "sample"):
        if not _same_bits(old[dim].values, new[dim].values):
            fail(dim, f"must be kept, got {_short(new[dim].values.tolist())}")
    t_old, t_new = old["t"].values, new["t"].values
    checked = 0
    for name in old.variables:
        if name == "t":
            continue
        if name not in new.variables:
            fail(name, "is missing from the converted Dataset")
        a, b = old[name], new[name]
        if "t" not in a.dims:
            if a.dims != b.dims or not _same_bits(a.values, b.values):
                fail(name, "must be kept unchanged")
            checked += a.size
            continue
        if b.dims != tuple("point" if d == "t" else d for d in a.dims):
            fail(name, f"must have dimensions {a.dims} with t as point, got {b.dims}")
        for i, n in enumerate(old["size"].values):
            keep = t_new[i] >= 0
            if not np.all(keep[: keep.sum()]):
                fail("t", f"of size {n} must be padded after its last point only")
            steps = t_new[i][keep]
            where = np.searchsorted(t_old, steps)
            if not (np.all(where < t_old.size) and np.array_equal(t_old[where], steps)):
                fail("t", f"of size {n} must be a subset of the format-1 t")
            off = np.setdiff1d(np.arange(t_old.size), where)
            x = a.isel(size=i).transpose(..., "t").values
            y = b.isel(size=i).transpose(..., "point").values
            if not _same_bits(x[..., where], y[..., keep]):
                fail(name, f"of size {n} must equal the format-1 values at the same t")
            # format 1's t_over_N is t / N at every step of the union: not data
            if name != "t_over_N" and not np.all(np.isnan(x[..., off])):
                fail(name, f"of size {n} holds values at steps off its grid: they would be lost")
            if not np.all(np.isnan(y[..., ~keep])):
                fail(name, f"of size {n} must be NaN in the padding")
            checked += x.size
    return checked


def upgrade(old: xr.Dataset) -> xr.Dataset:
    """A format-1 Dataset in the format-2 schema (see the module docstring): the same
    variables (format 1's units and long names brought to the current ones), the same
    values at the same (size, t, sample), checked with :func:`check_upgrade`; the original
    provenance is kept, with a line in ``history``."""
    version = old.attrs.get("jaxshear_format_version")
    if version != 1 or "t" not in old.dims:
        raise ValueError(
            f"jaxshear_format_version must be 1 (with a t dimension) to upgrade, got "
            f"{_short(version)}"
        )
    scene = scene_of(old)
    results = {int(n): _from_format1(old, scene, int(n)) for n in old["size"].values}
    new = to_dataset(scene, results)
    new = new.drop_vars([v for v in new.data_vars if v not in old.data_vars])
    attrs = dict(old.attrs)
    attrs["Conventions"] = CONVENTIONS
    attrs["jaxshear_format_version"] = FORMAT_VERSION
    attrs.update(description(scene))
    created = old.attrs.get("created", "")
    if created:
        attrs.setdefault("date_created", created)
    attrs.setdefault("product_version", old.attrs.get("jaxshear_version", __version__))
    now = _now()
    attrs["date_modified"] = now
    line = (
        f"{now}: converted from jaxshear format 1 to {FORMAT_VERSION} by jaxshear "
        f"{__version__} (dimensions (size, point); values unchanged)"
    )
    attrs["history"] = f"{old.attrs['history']}\n{line}" if old.attrs.get("history") else line
    first = ("Conventions", "title", "summary", "keywords", "date_created", "date_modified")
    new.attrs = {k: attrs[k] for k in first if k in attrs} | {
        k: v for k, v in attrs.items() if k not in first
    }
    check_upgrade(old, new)
    return new


# --- files --------------------------------------------------------------------------


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _local_locks():
    """Inside a Dask worker, xarray guards every netCDF write with a lock of the Dask
    scheduler (a round trip to it per variable written: 64 checkpoints of a small part took
    17 s instead of 3.9 s); the file is this process's own, so its writes take local locks
    (xarray chooses them by dask's ``scheduler`` setting)."""
    if "distributed" not in sys.modules:
        return contextlib.nullcontext()
    import dask

    return dask.config.set(scheduler="synchronous")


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
        with _local_locks():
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


def _read(path: Path) -> xr.Dataset:
    """The file as stored (format 1 or 2), in memory; t keeps its integer fill."""
    if not path.is_file():
        raise FileNotFoundError(f"result file {str(path)!r} does not exist")
    with xr.open_dataset(path, engine="netcdf4", mask_and_scale={"t": False}) as ds:
        ds = ds.load()
    if "scene" not in ds.attrs:
        raise ValueError(f"{str(path)!r} is not a jaxshear result (no 'scene' attribute)")
    version = ds.attrs.get("jaxshear_format_version")
    if version not in (1, FORMAT_VERSION):
        raise ValueError(
            f"{str(path)!r}: jaxshear_format_version must be 1 or {FORMAT_VERSION} for this "
            f"jaxshear {__version__}, got {_short(version)}"
        )
    return ds


def open_result(path: str | Path) -> xr.Dataset:
    """Read a jaxshear netCDF file into memory (the file is closed afterwards); a
    format-1 file is converted to the current schema (:func:`upgrade`)."""
    ds = _read(Path(path))
    if ds.attrs.get("jaxshear_format_version") == 1:
        return upgrade(ds)
    return ds


def migrate_file(path: str | Path) -> dict:
    """Rewrite a format-1 result file in place in the current format (atomically), after
    checking the conversion (:func:`check_upgrade`), then read the new file back and check
    it again against the old one. A current file is left as it is. Returns what was done:
    ``{"path", "from", "to", "values"}`` (values: the number of values compared)."""
    path = Path(path)
    old = _read(path)
    version = int(old.attrs["jaxshear_format_version"])
    if version == FORMAT_VERSION:
        return {"path": str(path), "from": version, "to": version, "values": 0}
    new = upgrade(old)
    write_netcdf(new, path)
    back = _read(path)
    xr.testing.assert_identical(back, new)
    checked = check_upgrade(old, back)
    return {"path": str(path), "from": version, "to": FORMAT_VERSION, "values": checked}


def scene_of(ds: xr.Dataset) -> Scene:
    """The scene that produced a Dataset (from its ``scene`` attribute)."""
    return Scene.from_toml_string(ds.attrs["scene"])
