"""The Dataset schema, netCDF round trip, atomic writes, provenance."""

import importlib.util
import re
import shutil
import subprocess
import uuid
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import jaxshear
import jaxshear.files.io
from jaxshear.files import provenance
from jaxshear.files.netcdf import write_netcdf

ROOT = Path(__file__).resolve().parent.parent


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
    ds = jaxshear.run(s)
    xr.testing.assert_identical(jaxshear.open_result(tmp_path / "x.nc"), ds)


def test_open_result_refuses_other_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        jaxshear.open_result(tmp_path / "none.nc")
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(tmp_path / "other.nc", engine="netcdf4")
    with pytest.raises(ValueError, match="is not a jaxshear result"):
        jaxshear.open_result(tmp_path / "other.nc")


# --- git_commit: jaxshear's own commit, never another repository's --------------------
def git(folder, *args):
    return subprocess.run(
        ["git", "-c", "user.name=t", "-c", "user.email=t@example.org", "-C", str(folder), *args],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()


def new_repository(folder):
    """A git repository at ``folder`` with one commit of a file of its own."""
    folder.mkdir(parents=True, exist_ok=True)
    git(folder, "init", "-q")
    (folder / "README").write_text("another project\n")
    git(folder, "add", ".")
    git(folder, "commit", "-q", "-m", "start")


def copy_package(top, pyproject):
    """A copy of the jaxshear package in ``top``, beside ``pyproject`` (text, or none)."""
    shutil.copytree(
        ROOT / "jaxshear", top / "jaxshear", ignore=shutil.ignore_patterns("__pycache__")
    )
    if pyproject is not None:
        (top / "pyproject.toml").write_text(pyproject)


def git_commit_of(package):
    """git_commit() as the provenance module of the package at ``package`` reports it."""
    name = f"provenance_copy_{uuid.uuid4().hex}"
    spec = importlib.util.spec_from_file_location(name, package / "files" / "provenance.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.git_commit()


@pytest.mark.parametrize(
    ("where", "pyproject"),
    [
        pytest.param(".", None, id="top-level-without-pyproject"),
        pytest.param(".", '[project]\nname = "someone-else"\n', id="another-project"),
        pytest.param(
            "vendor/jaxshear-src", '[project]\nname = "jaxshear"\n', id="below-the-top-level"
        ),
        pytest.param("site-packages", None, id="installed-wheel"),
    ],
)
def test_git_commit_of_a_copy_in_another_repository_is_unknown(tmp_path, where, pyproject):
    repo = tmp_path / "other"
    new_repository(repo)
    copy_package(repo / where, pyproject)
    git(repo, "add", ".")
    git(repo, "commit", "-q", "-m", "vendored")
    assert git_commit_of(repo / where / "jaxshear") == "unknown"


def test_git_commit_of_a_jaxshear_repository_is_its_head(tmp_path):
    repo = tmp_path / "jaxshear-clone"
    new_repository(repo)
    copy_package(repo, (ROOT / "pyproject.toml").read_text())
    git(repo, "add", ".")
    git(repo, "commit", "-q", "-m", "jaxshear")
    head = git(repo, "rev-parse", "HEAD")
    assert re.fullmatch(r"[0-9a-f]{40}", head)
    assert git_commit_of(repo / "jaxshear") == head
    (repo / "jaxshear" / "core" / "rng.py").write_text("# changed\n", encoding="utf-8")
    assert git_commit_of(repo / "jaxshear") == head + "-dirty"
    (repo / "README").write_text("changed outside the package\n")
    git(repo, "checkout", "-q", "--", "jaxshear")
    assert git_commit_of(repo / "jaxshear") == head


def test_git_commit_of_this_checkout():
    """The tests' own checkout (when it is a git checkout, as in CI) records its HEAD."""
    try:
        top = git(ROOT, "rev-parse", "--show-toplevel")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("the tests do not run from a git checkout")
    if Path(top).resolve() != ROOT:
        pytest.skip("the tests do not run from a git checkout of jaxshear")
    commit = provenance.git_commit()
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?", commit), commit
    assert commit.removesuffix("-dirty") == git(ROOT, "rev-parse", "HEAD")
