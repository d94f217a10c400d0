"""The Dataset schema, netCDF round trip, atomic writes, provenance."""

import numpy as np
import pytest
import xarray as xr

import jaxshear
from jaxshear.io import write_netcdf


def test_schema_holds_means_sems_per_sample_and_windows(tiny_result, tiny_scene):
    ds = tiny_result
    assert list(ds["size"].values) == [8, 12]
    assert list(ds["n_samples"].values) == [3, 2]
    assert list(ds["steps"].values) == [32, 48]
    for name in jaxshear.DEFAULT_OBSERVABLES:
        for v in (name, f"{name}_sem", f"{name}_window", f"{name}_window_sem"):
            assert ds[v].dims == ("size", "point")
        assert ds[f"{name}_per_sample"].dims == ("size", "sample", "point")
    # each size on its own grid, from point 0 on; size 8 (one point fewer) padded at the end
    assert ds["t"].dtype == np.int64
    np.testing.assert_array_equal(ds["t"].sel(size=8), [*tiny_scene.time_grid(8), -1])
    np.testing.assert_array_equal(ds["t"].sel(size=12), tiny_scene.time_grid(12))
    np.testing.assert_array_equal(ds["t_over_N"].sel(size=12), tiny_scene.time_grid(12) / 12)
    assert np.isnan(ds["t_over_N"].sel(size=8)[-1])
    # the size-12 run has 2 samples and records up to t = 48; size 8 stops at 32
    per = ds["mean_density_per_sample"]
    assert np.isnan(per.sel(size=12, sample=2)).all()
    assert np.isnan(ds["mean_density"].sel(size=8)[-1])
    assert np.isfinite(ds["mean_density"].sel(size=8)[:-1]).all()  # no holes
    assert np.isfinite(ds["mean_density"].sel(size=12)).all()
    assert np.isnan(ds["hamming_distance"].isel(point=0)).all()
    # the mean and SEM are those of the per-sample values
    sel = per.sel(size=8).isel(point=slice(0, -1))
    np.testing.assert_array_equal(ds["mean_density"].sel(size=8)[:-1], sel.mean("sample"))
    np.testing.assert_allclose(
        ds["mean_density_sem"].sel(size=8)[:-1],
        sel.std("sample", ddof=1) / np.sqrt(3),
        rtol=1e-12,
    )
    snap = ds["snapshots_N12"]
    assert snap.dims == ("snapshot_sample_N12", "snapshot_t_N12", "x_N12", "y_N12")
    assert list(snap["snapshot_t_N12"].values) == [12, 48]
    assert list(snap["snapshot_sample_N12"].values) == [1]
    x = np.arange(12)[:, None]
    y = np.arange(12)[None, :]
    assert np.isnan(snap.values[..., (x + y) % 2 == 1]).all()  # off the tilted lattice
    assert np.isfinite(snap.values[..., (x + y) % 2 == 0]).all()


def test_cf_attributes_and_provenance(tiny_result, tiny_scene):
    ds = tiny_result
    for v in list(ds.data_vars) + list(ds.coords):
        assert ds[v].attrs.get("units"), v
        assert ds[v].attrs.get("long_name"), v
    for key in (
        "Conventions",
        "title",
        "history",
        "source",
        "references",
        "jaxshear_version",
        "git_commit",
        "jax_version",
        "backend",
        "prng_impl",
        "scene",
        "seed",
        "created",
    ):
        assert key in ds.attrs, key
    assert ds.attrs["prng_impl"] == "threefry2x32"
    assert jaxshear.scene_of(ds) == tiny_scene


def test_netcdf_round_trip(tiny_result, tiny_scene, tmp_path):
    path = write_netcdf(tiny_result, tmp_path / "out" / "r.nc")
    back = jaxshear.open_result(path)
    xr.testing.assert_identical(back, tiny_result)
    assert jaxshear.scene_of(back) == tiny_scene
    assert [p.name for p in path.parent.iterdir()] == ["r.nc"]  # no temporary left


def test_failed_write_leaves_the_old_file_and_no_temporary(tiny_result, tmp_path, monkeypatch):
    path = write_netcdf(tiny_result, tmp_path / "r.nc")
    before = path.read_bytes()

    def broken(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken)
    with pytest.raises(OSError, match="No space left"):
        write_netcdf(tiny_result, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["r.nc"]


def test_run_writes_to_the_scene_output(tiny_scene, tmp_path):
    s = tiny_scene.replace(output=str(tmp_path / "x.nc"), sizes=(8,), samples=1, snapshots={})
    ds = jaxshear.run(s, progress=False)
    xr.testing.assert_identical(jaxshear.open_result(tmp_path / "x.nc"), ds)


def test_open_result_refuses_other_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        jaxshear.open_result(tmp_path / "none.nc")
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(tmp_path / "other.nc", engine="netcdf4")
    with pytest.raises(ValueError, match="is not a jaxshear result"):
        jaxshear.open_result(tmp_path / "other.nc")
