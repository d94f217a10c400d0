"""Format 1 files (before the per-sample layout of format 2): read as results, and upgraded
to the current format, checked value by value (docs/output-format.md)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from jaxshear._version import __version__
from jaxshear.files.io import _result, scene_of, to_dataset
from jaxshear.files.provenance import (
    CONVENTIONS,
    FORMAT_VERSION,
    _now,
    _short,
    description,
)
from jaxshear.files.scene import Scene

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
