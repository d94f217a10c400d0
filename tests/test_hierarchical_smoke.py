"""The hierarchical experiment scripts end to end at smoke sizes (seconds)."""

import subprocess
import sys
from pathlib import Path

import pytest

import jaxshear

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments" / "hierarchical"


@pytest.mark.slow
def test_run_all_and_make_figures_at_smoke_sizes(tmp_path):
    results, docs = tmp_path / "results", tmp_path / "docs"
    proc = subprocess.run(
        [sys.executable, str(EXPERIMENTS / "run_all.py"), "--smoke", "--out", str(results)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("hier_b2s2", "hier_b3s2", "hier_b2s3"):
        ds = jaxshear.open_result(results / f"{name}.nc")
        assert ds.attrs["partial"] == 0
        assert jaxshear.scene_of(ds).lattice == "hierarchical"
    proc = subprocess.run(
        [
            sys.executable,
            str(EXPERIMENTS / "make_figures.py"),
            "--results",
            str(results),
            "--docs",
            str(docs),
            "--boot",
            "10",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for png in ("hierarchical", "time_scale"):
        assert (docs / f"{png}.png").stat().st_size > 10_000, png
    claims = (docs / "claims.md").read_text()
    for claim in ("t/N^(1/ln 2)", "a1 t^-e1 + a2 t^-e2", "effective exponent", "(b s)^n"):
        assert claim in claims, claim


def test_every_scene_file_is_valid():
    for path in sorted(EXPERIMENTS.glob("*.toml")):
        scene = jaxshear.Scene.from_toml(path)
        assert scene.lattice == "hierarchical"
