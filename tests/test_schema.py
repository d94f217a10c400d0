"""The result schema (format 2): each size on its own grid, CF units and ACDD attributes,
format-1 files read and migrated exactly, partial results marked in plots."""

import datetime
import shutil
from pathlib import Path

import cf_units
import matplotlib.pyplot as plt
import netCDF4
import numpy as np
import pytest
import xarray as xr
from conftest import python

import jaxshear
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics.observables import NAMES, OBSERVABLES, defined_on
from jaxshear.files import io, netcdf, plots, provenance, upgrade

FORMAT1 = Path(__file__).resolve().parent / "data" / "format1_partial.nc"
# The format-1 fixture is the tiny scene of conftest.py stopped early by jaxshear 0.1.0
# (format 1): size 8 finished (t up to 32), size 12 stopped at step 28 of 48, so the
# union t axis holds 32 (off size 12's grid) and 40, 48 (beyond size 8's).

SQUARE_BOND = jaxshear.Scene(
    name="sb",
    lattice="square",
    disorder="bond",
    sizes=(6,),
    samples=2,
    steps=12,
    observables=defined_on(Lattice("square", "bond", 6, 6)),
    snapshots={"steps": [12]},
)
SQUARE_SITE = SQUARE_BOND.replace(  # the observables defined on sites only (the walls)
    name="ss", disorder="site", sizes=(8,), observables=defined_on(Lattice("square", "site", 8, 8))
)
HIERARCHICAL = jaxshear.Scene(
    name="h",
    lattice="hierarchical",
    disorder="bond",
    sizes=(4,),
    samples=2,
    steps=12,
    snapshots={"steps": [12]},
)


@pytest.fixture(scope="module")
def files(tiny_result, tmp_path_factory):
    """Result files of every lattice and disorder (all observables where defined), as
    written and read back."""
    folder = tmp_path_factory.mktemp("schema")
    out = {"tilted site": netcdf.write_netcdf(tiny_result, folder / "tiny.nc")}
    for scene in (SQUARE_BOND, SQUARE_SITE, HIERARCHICAL):
        out[f"{scene.lattice} {scene.disorder}"] = netcdf.write_netcdf(
            jaxshear.run(scene, write=False), folder / f"{scene.name}.nc"
        )
    return {k: jaxshear.open_result(p) for k, p in out.items()}


def test_every_units_attribute_is_valid_udunits(files):
    for kind, ds in files.items():
        names = list(ds.variables)
        assert any(n.startswith("snapshots_N") for n in names), kind
        for name in names:
            units = ds[name].attrs.get("units")
            assert units is not None, (kind, name)
            assert ds[name].attrs.get("long_name"), (kind, name)
            assert cf_units.Unit(units).is_dimensionless(), (kind, name, units)
    assert "bond_step" in files["square bond"].variables
    held = set(files["square bond"].data_vars) | set(files["square site"].data_vars)
    assert {f"{n}_per_sample" for n in NAMES} <= held


def test_global_attributes_follow_cf_and_acdd(files):
    for kind, ds in files.items():
        a = ds.attrs
        assert a["Conventions"] == "CF-1.8, ACDD-1.3", kind
        for key in ("title", "summary", "keywords", "history", "source", "references"):
            assert isinstance(a[key], str), (kind, key)
            assert a[key].strip(), (kind, key)
        assert a["product_version"] == jaxshear.__version__
        assert a["date_created"] == a["created"]
        datetime.datetime.strptime(a["date_created"], "%Y-%m-%dT%H:%M:%SZ")
        assert a["jaxshear_format_version"] == provenance.FORMAT_VERSION == 2
    summary = files["hierarchical bond"].attrs["summary"]
    assert "hierarchical (diamond) lattice with 2 branches of 2 bonds" in summary
    assert "mean_density, hamming_distance, band_density" in summary


def test_creator_and_institution_come_from_the_environment(monkeypatch, tiny_scene):
    for var in provenance.CREATOR_ENV.values():
        monkeypatch.delenv(var, raising=False)
    attrs = provenance.provenance(tiny_scene)
    assert not {"creator_name", "creator_email", "institution"} & set(attrs)
    monkeypatch.setenv("JAXSHEAR_CREATOR_NAME", " A. Person ")
    monkeypatch.setenv("JAXSHEAR_INSTITUTION", "Some Institute")
    attrs = provenance.provenance(tiny_scene)
    assert attrs["creator_name"] == "A. Person"
    assert attrs["institution"] == "Some Institute"
    assert "creator_email" not in attrs
    monkeypatch.setenv("JAXSHEAR_CREATOR_EMAIL", "a@b\nc")
    with pytest.raises(ValueError, match=r"JAXSHEAR_CREATOR_EMAIL must be one line .*'a@b\\nc'"):
        provenance.provenance(tiny_scene)


def test_each_size_is_one_series_on_its_own_grid(files):
    for kind, ds in files.items():
        scene = jaxshear.scene_of(ds)
        for n in ds["size"].values:
            grid = scene.time_grid(int(n))
            one = ds.sel(size=n)
            t = one["t"].values
            np.testing.assert_array_equal(t[: grid.size], grid)
            assert np.all(t[grid.size :] == io.T_FILL), (kind, n)
            s = io.series(ds, int(n))
            np.testing.assert_array_equal(s["t"], grid)
            np.testing.assert_array_equal(s["t_over_N"], grid / n)
            for name in scene.observables:
                values = s[name].values
                if OBSERVABLES[name].waiting_times:  # values from each waiting time on
                    reached = grid[:, None] >= one["waiting_time_steps"].values[None, :]
                    assert np.isfinite(values[reached]).all(), (kind, n, name)
                    assert np.isnan(values[~reached]).all(), (kind, n, name)
                    continue
                first = 1 if OBSERVABLES[name].missing_at_zero else 0
                assert np.isfinite(values[first:]).all(), (kind, n, name)  # no holes
                assert np.isnan(one[name].values[grid.size :]).all()  # padding
    tiny = files["tilted site"]
    assert tiny.sizes["point"] == tiny_points(tiny)
    with pytest.raises(ValueError, match=r"size must be one of the result's sizes \[8, 12\]"):
        io.series(tiny, 16)


def tiny_points(ds):
    return max(jaxshear.scene_of(ds).time_grid(int(n)).size for n in ds["size"].values)


def test_t_is_written_as_int64_with_its_fill_value(tiny_result, tmp_path):
    path = netcdf.write_netcdf(tiny_result, tmp_path / "r.nc")
    with netCDF4.Dataset(path) as nc:
        t = nc.variables["t"]
        assert t.dtype == np.int64
        assert t.dimensions == ("size", "point")
        assert t.getncattr("_FillValue") == -1
        assert t.getncattr("units") == "1"
    back = jaxshear.open_result(path)
    assert back["t"].dtype == np.int64
    np.testing.assert_array_equal(back["t"], tiny_result["t"])


def test_from_dataset_refuses_a_t_that_is_not_the_scene_grid(tiny_result, tiny_scene):
    bad = tiny_result.copy(deep=True)
    bad["t"].values[0, 3] = 7
    with pytest.raises(ValueError, match=r"t of size 8 must be the scene's time grid .* -1"):
        io.from_dataset(bad, tiny_scene, 8)
    assert io.from_dataset(bad, tiny_scene, 12) is not None


def old_file():
    """The format-1 fixture as stored (t the union of the sizes' grids)."""
    with xr.open_dataset(FORMAT1, engine="netcdf4") as ds:
        return ds.load()


def test_a_format1_file_is_read_with_every_value_at_its_size_and_step():
    old = old_file()
    assert old.attrs["jaxshear_format_version"] == 1
    assert old["mean_density"].dims == ("size", "t")
    new = jaxshear.open_result(FORMAT1)
    scene = jaxshear.scene_of(new)
    assert new.attrs["jaxshear_format_version"] == 2
    assert new["mean_density_per_sample"].dims == ("size", "sample", "point")
    np.testing.assert_array_equal(new["t"].sel(size=8), [*scene.time_grid(8), -1])
    np.testing.assert_array_equal(new["t"].sel(size=12), scene.time_grid(12))
    union = old["t"].values
    compared = 0
    for name in old.data_vars:
        if "t" not in old[name].dims:
            np.testing.assert_array_equal(new[name].values, old[name].values)
            assert new[name].dtype == old[name].dtype
            continue
        for n in (8, 12):
            grid = scene.time_grid(n)
            a = old[name].sel(size=n, t=grid).values
            b = new[name].sel(size=n).isel(point=slice(0, grid.size)).values
            assert a.dtype == b.dtype == np.float64
            np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
            assert a[~np.isnan(a)].tobytes() == b[~np.isnan(b)].tobytes(), (name, n)
            off = old[name].sel(size=n, t=np.setdiff1d(union, grid)).values
            assert np.isnan(off).all(), (name, n)  # nothing is lost
            compared += np.isfinite(a).sum()
    assert compared > 500
    # the partial run is still partial, its provenance kept, the conversion in its history
    for key in ("partial", "step_reached", "size_reached", "created", "git_commit", "seed"):
        assert new.attrs[key] == old.attrs[key], key
    assert new.attrs["step_reached"] == 28
    first, line = new.attrs["history"].splitlines()
    assert first == old.attrs["history"]
    assert "converted from jaxshear format 1 to 2" in line
    assert new.attrs["date_created"] == old.attrs["created"]
    assert old["hamming_distance"].attrs["units"] == "cells"
    assert new["hamming_distance"].attrs["units"] == "1"
    # and it reads as the EnsembleResult of each size
    r = io.from_dataset(new, scene, 12)
    np.testing.assert_array_equal(r.t, scene.time_grid(12))
    assert np.isnan(r.values["mean_density"][:, -2:]).all()  # not reached: step 28


def test_check_upgrade_finds_a_changed_or_a_lost_value():
    old = netcdf._read(FORMAT1)
    new = upgrade.upgrade(old)
    assert upgrade.check_upgrade(old, new) > 1000
    changed = new.copy(deep=True)
    v = changed["band_density_per_sample"].values
    v[1, 0, 4] = np.nextafter(v[1, 0, 4], 1.0)  # one bit
    with pytest.raises(ValueError, match="band_density_per_sample of size 12 must equal"):
        upgrade.check_upgrade(old, changed)
    lost = old.copy(deep=True)
    lost["mean_density"].loc[{"size": 12, "t": 32}] = 0.5  # a value off size 12's grid
    with pytest.raises(ValueError, match="mean_density of size 12 holds values at steps off"):
        upgrade.upgrade(lost)


def test_migrate_file_rewrites_a_format1_file_in_place(tmp_path):
    path = tmp_path / "old.nc"
    shutil.copy(FORMAT1, path)
    done = netcdf.migrate_file(path)
    assert (done["from"], done["to"]) == (1, 2)
    assert done["values"] > 1000
    with xr.open_dataset(path, engine="netcdf4") as ds:
        assert ds.attrs["jaxshear_format_version"] == 2
        assert "point" in ds.dims
        assert "t" not in ds.dims
    again = netcdf.migrate_file(path)
    assert (again["from"], again["values"]) == (2, 0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.nc"]


def test_plots_of_a_partial_result_say_partial_with_the_step_reached(tiny_result):
    partial = jaxshear.open_result(FORMAT1)
    for make in (plots.observables_figure, plots.snapshots_figure):
        fig = make(partial)
        text = fig.get_suptitle()
        plt.close(fig)
        assert text.startswith("PARTIAL (size 12 at step 28): jaxshear"), text
        fig = make(tiny_result)
        assert "PARTIAL" not in fig.get_suptitle()
        plt.close(fig)


PLOT_IN_A_FRESH_PROCESS = """
import sys
import matplotlib
import jaxshear, jaxshear.files.plots
backends = [matplotlib.get_backend()]
ds = jaxshear.open_result(sys.argv[1])
jaxshear.files.plots.plot_observables(ds, sys.argv[2] + "/obs.png")
jaxshear.files.plots.plot_snapshots(ds, sys.argv[2] + "/snap.png")
backends.append(matplotlib.get_backend())
print(backends, "matplotlib.pyplot" in sys.modules)
"""


def test_plotting_leaves_the_users_matplotlib_backend_alone(files, tmp_path):
    """Importing jaxshear.files.plots and writing figures neither switches matplotlib's backend
    (here svg, chosen by the user with MPLBACKEND) nor loads pyplot."""
    result = files["tilted site"].encoding["source"]
    proc = python("-c", PLOT_IN_A_FRESH_PROCESS, result, tmp_path, MPLBACKEND="svg")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "['svg', 'svg'] False", proc.stdout
    for png in ("obs.png", "snap.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
