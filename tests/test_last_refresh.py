"""Snapshots of the cells' last-refresh steps (``[snapshots] last_refresh = true``,
``Record(snapshot_last_refresh=True)``): against the plain NumPy dynamics step by step on
the square and tilted lattices, through the netCDF file, resumed after a stop and merged
from parts bit for bit; refused in one line without the refresh times."""

import numpy as np
import pytest
import reference as ref
from conftest import StopAfter
from conftest import assert_same_dataset as assert_same_result
from test_dynamics import words_of

import jaxshear
from jaxshear.core.lattice import Lattice
from jaxshear.files.tables import SceneError
from jaxshear.runs.merging import merge
from jaxshear.runs.runner import Checkpointing, run

BITS = 20


@pytest.mark.parametrize(
    ("lattice", "width"),
    [("square", 6), pytest.param("tilted", 8, marks=pytest.mark.extended)],
)
def test_last_refresh_snapshots_match_the_numpy_dynamics(lattice, width):
    length, seed, steps, snaps = 7, 4, 60, (0, 1, 17, 60)
    lat = Lattice(lattice, "site", length, width)
    model = jaxshear.model(
        lattice, "site", length=length, width=width, observables=["age_distribution"]
    )
    record = jaxshear.Record(snapshot_steps=snaps, snapshot_last_refresh=True)
    res = jaxshear.simulate(model, samples=2, steps=steps, seed=seed, record=record)
    assert res.last_refresh.dtype == np.int32
    assert res.last_refresh.shape == (2, len(snaps), *lat.public_shape)
    valid = lat.valid_mask()
    for s in range(2):
        m0 = np.asarray(words_of(seed, s, shape=lat.public_shape)) >> (32 - BITS)
        dyn = ref.Dynamics(m0, lattice, "site", BITS)
        last = np.full(lat.public_shape, -1)
        for t in range(steps + 1):
            if t in snaps:  # the field after t refreshes: those of steps 0..t-1
                want = np.where(valid, last, -2)
                got = res.last_refresh[s, snaps.index(t)]
                np.testing.assert_array_equal(got, want, err_msg=f"t = {t}")
                dens = np.where(valid, (2 * dyn.m + 1) / 2 ** (BITS + 1), np.nan)
                np.testing.assert_array_equal(res.snapshots[s, snaps.index(t)], dens)
            if t < steps:
                dyn.step(words_of(seed, s, step=t, n=lat.band_cells))
                for cells in dyn.refreshed:
                    last[cells] = t
    assert (res.last_refresh[:, 0][:, valid] == -1).all()  # nothing refreshed at t = 0
    assert (res.last_refresh[:, -1][:, valid] >= 0).any()


SCENE = """\
name = "ages"
lattice = "square"
disorder = "site"
sizes = [8, 12]
samples = [4, 4]
seed = 12
steps = 200
observables = ["mean_density", "age_distribution"]

[grid]
linear_until = 4
points_per_decade = 6

[snapshots]
steps = [30, 200]
samples = [0, 2, 3]
last_refresh = true
"""
KW = {"execution": jaxshear.Execution(batch_size=2, chunk=16)}


@pytest.mark.extended  # 8 s; the default pass checks the values against NumPy above
def test_last_refresh_snapshots_go_through_files_resume_and_merge(tmp_path):
    scene = jaxshear.Scene.from_toml_string(SCENE)
    assert "last_refresh = true" in scene.to_toml()
    assert "last_refresh" not in scene.replace(snapshots={"steps": [30]}).to_toml()
    whole = run(scene, output=tmp_path / "whole.nc", **KW)
    for n in (8, 12):
        got = whole[f"last_refresh_N{n}"]
        assert got.dtype == np.int32
        assert got.attrs["units"] == "1"
        assert "never refreshed" in got.attrs["long_name"]
        assert got.dims == whole[f"snapshots_N{n}"].dims
        assert (got.values[:, -1] >= -1).all()
        assert (got.values[:, -1] < 200).all()
    # stopped after a few chunks and resumed: the same file
    out = tmp_path / "stopped.nc"
    ck = Checkpointing(every_chunks=2, every_minutes=None)
    assert run(scene, output=out, checkpoint=ck, stop=StopAfter(5), **KW).attrs["partial"]
    assert_same_result(run(scene, output=out, checkpoint=ck, resume=True, **KW), whole)
    # run in parts by samples, merged: the same data
    parts = [tmp_path / "a.nc", tmp_path / "b.nc"]
    run(scene, output=parts[0], samples=(0, 2), **KW)
    run(scene, output=parts[1], samples=(2, 4), **KW)
    assert_same_result(merge(parts, tmp_path / "merged.nc"), whole, attrs=False)


def test_last_refresh_without_the_refresh_times_is_refused_in_one_line():
    text = SCENE.replace('observables = ["mean_density", "age_distribution"]', "")
    with pytest.raises(SceneError, match=r"snapshots\.last_refresh") as e:
        jaxshear.Scene.from_toml_string(text)
    assert "\n" not in str(e.value)
    assert "age_distribution" in str(e.value)
    record = jaxshear.Record(snapshot_steps=(3,), snapshot_last_refresh=True)
    with pytest.raises(ValueError, match="refresh times") as e:
        jaxshear.simulate(jaxshear.model("square", size=8), samples=1, steps=5, record=record)
    assert "\n" not in str(e.value)
    with pytest.raises(TypeError, match="snapshot_last_refresh"):
        jaxshear.Record(snapshot_last_refresh=1)
