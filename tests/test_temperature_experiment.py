"""The paired finite-temperature experiment (experiments/temperature/run_all.py) at smoke
sizes, in process: its scenes run in parts (one size split by samples), a merged result
equals its parts sample for sample, and two temperatures of the one seed are paired by
jaxshear.analysis.pairing (their initial fields agree although their first bands differ)."""

import importlib.util
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import jaxshear
from jaxshear import analysis as A

ROOT = Path(__file__).resolve().parent.parent


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# experiments/scenes.py under a name of its own (tests/golden has a scenes module too),
# standing in for "scenes" while run_all.py imports it
scenes = _load("experiment_scenes", ROOT / "experiments" / "scenes.py")
_held = sys.modules.get("scenes")
sys.modules["scenes"] = scenes
try:
    run_all = _load("temperature_run_all", ROOT / "experiments" / "temperature" / "run_all.py")
finally:
    if _held is None:
        del sys.modules["scenes"]
    else:
        sys.modules["scenes"] = _held


@pytest.mark.extended  # 9 s; the runner's parts at smoke sizes, not a kernel path
def test_the_temperature_parts_merge_into_their_scene_and_pair_across_temperatures(tmp_path):
    jobs = [("anneal_T0p03", 6, 1), ("anneal_T0p03", 8, 2), ("anneal_T0", 6, 1)]
    status = scenes.run_parts(
        run_all.HERE, jobs, tmp_path, run_all.smoke, log=lambda m: None, merge=False
    )
    assert status == 0
    parts = sorted((tmp_path / "parts").glob("anneal_T0p03-*.nc"))
    assert [p.name for p in parts] == [
        "anneal_T0p03-N6-s0-2.nc",
        "anneal_T0p03-N8-s0-1.nc",
        "anneal_T0p03-N8-s1-2.nc",
    ]
    held = {p: jaxshear.open_result(p).load() for p in parts}
    hot = run_all.smoke(jaxshear.Scene.from_toml(run_all.HERE / "anneal_T0p03.toml"))
    cold = run_all.smoke(jaxshear.Scene.from_toml(run_all.HERE / "anneal_T0.toml"))
    assert scenes.merge_parts(hot, tmp_path, log=lambda m: None)
    assert not any(p.exists() for p in parts)  # the merged file holds them
    merged = jaxshear.open_result(tmp_path / "anneal_T0p03.nc")
    assert jaxshear.scene_of(merged) == hot
    for part in held.values():
        n = int(part["size"].values[0])
        first, count = int(part["first_sample"][0]), int(part["n_samples"][0])
        for name in [v for v in part.data_vars if "sample" in part[v].dims]:
            want = part[name].sel(size=n).values
            got = merged[name].sel(size=n).isel(sample=slice(first, first + count)).values
            k = want.shape[-1]  # the merged file pads the time points of smaller sizes
            np.testing.assert_array_equal(got[..., :k], want, err_msg=name)
            assert got.shape[:-1] == want.shape[:-1]
            if got.dtype.kind == "f":
                assert np.isnan(got[..., k:]).all(), name
    # T = 0 was a part of its own size only: not merged, its part kept
    assert not scenes.merge_parts(cold, tmp_path, log=lambda m: None)
    scenes.run_parts(
        run_all.HERE, [("anneal_T0", 8, 1)], tmp_path, run_all.smoke, log=lambda m: None
    )
    zero = jaxshear.open_result(tmp_path / "anneal_T0.nc")
    assert A.pairing(zero, merged) == ""
    other = tmp_path / "other.nc"
    shutil.copy(tmp_path / "anneal_T0.nc", other)
    with jaxshear.open_result(other) as ds:
        moved = ds.load()
    moved["band_density_per_sample"][0, 0, 0] += 0.25
    with pytest.raises(A.NotPaired, match="mean initial density differs"):
        A.require_paired(moved, merged)
