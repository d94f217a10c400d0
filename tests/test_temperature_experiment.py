"""The finite-temperature experiment (experiments/temperature/) runs at smoke sizes: one
scene at T > 0 through run_all.py, in a process of its own, to a complete result file
with the observables of the committed runs."""

from pathlib import Path

from conftest import python

import jaxshear

ROOT = Path(__file__).resolve().parent.parent


def test_the_temperature_experiment_runs_at_smoke_sizes(tmp_path):
    run_all = ROOT / "experiments" / "temperature" / "run_all.py"
    proc = python(run_all, "--smoke", "--only", "temp_T0p1", "--out", tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    ds = jaxshear.open_result(tmp_path / "temp_T0p1.nc")
    assert ds.attrs["partial"] == 0
    assert jaxshear.scene_of(ds).temperature == 0.1
    assert {"band_overlap", "band_energy_excess", "free_energy", "hamming_distance"} <= set(ds)
