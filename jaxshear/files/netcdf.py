"""Result files: a Dataset written to netCDF atomically (a temporary file, then a rename,
under a lock), read back (format 1 files upgraded in memory), and migrated in place."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from jaxshear._version import __version__
from jaxshear.files.provenance import (
    FORMAT_VERSION,
    _short,
)
from jaxshear.files.upgrade import check_upgrade, upgrade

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
