"""The command line end to end: run, plot, info, scene, and bad input."""

import re

import numpy as np
import pytest
from conftest import TINY_SCENE, python

import jaxshear
from jaxshear.cli import main
from jaxshear.files.io import series


def jaxshear_cli(*args, cwd):
    return python("-m", "jaxshear", *args, cwd=cwd)


def test_run_plot_info_end_to_end(tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    proc = jaxshear_cli("run", "tiny.toml", "-o", "out/tiny.nc", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "wrote out/tiny.nc" in proc.stdout
    # not a terminal: no progress bar, only the memory plan
    lines = proc.stderr.splitlines()
    assert len(lines) == 2
    assert re.fullmatch(
        r"size 8: 3 samples in batches of 3 \(the L2 rule; autotuning off "
        r"\(JAXSHEAR_AUTOTUNE=0\)\), about [0-9.]+ KiB of memory per batch",
        lines[0],
    )
    assert re.fullmatch(
        r"size 12: 2 samples in batches of 2 \(the L2 rule; autotuning off "
        r"\(JAXSHEAR_AUTOTUNE=0\)\), about [0-9.]+ KiB of memory per batch",
        lines[1],
    )
    for name in ("tiny.nc", "tiny.png", "tiny-snapshots.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0, name
    ds = jaxshear.open_result(tmp_path / "out" / "tiny.nc")
    assert jaxshear.scene_of(ds) == jaxshear.Scene.from_toml_string(TINY_SCENE)
    by_step = series(ds, 12).swap_dims(point="t")
    assert np.isfinite(by_step["mean_density"].sel(t=48))

    (tmp_path / "out" / "tiny.png").unlink()
    assert main(["plot", str(tmp_path / "out" / "tiny.nc")]) == 0
    assert (tmp_path / "out" / "tiny.png").stat().st_size > 0


def test_info_and_scene(tiny_result, tmp_path, capsys):
    path = jaxshear.write_netcdf(tiny_result, tmp_path / "r.nc")
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "size N = 12: 2 samples, 48 steps (t/N up to 4)" in out
    assert "mean_density_per_sample ('size', 'sample', 'point')" in out
    assert 'lattice = "tilted"' in out
    assert main(["scene"]) == 0
    text = capsys.readouterr().out
    assert jaxshear.Scene.from_toml_string(text) == jaxshear.default_scene()


def test_bad_scene_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "bad.toml").write_text("sizes = [8]\nsteps = 5\nsamples = 0\n")
    proc = jaxshear_cli("run", "bad.toml", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == "jaxshear: error: samples must be >= 1, got 0\n"
    assert list(tmp_path.iterdir()) == [tmp_path / "bad.toml"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "missing.toml"], "scene file 'missing.toml' does not exist"),
        (["info", "missing.nc"], "result file 'missing.nc' does not exist"),
        (["plot", "missing.nc"], "result file 'missing.nc' does not exist"),
        (["run", "--chunk", "0"], "--chunk must be >= 1, got 0"),
    ],
)
def test_bad_input_in_process(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"jaxshear: error: {message}\n"


@pytest.mark.parametrize("command", [[], ["run"], ["plot"], ["info"], ["scene"]])
def test_help_on_every_command(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*command, "--help"])
    assert exc.value.code == 0
    assert "usage: jaxshear" in capsys.readouterr().out
