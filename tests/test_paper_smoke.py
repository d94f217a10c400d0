"""The paper's experiment scripts end to end at smoke sizes (seconds)."""

import subprocess
import sys
from pathlib import Path

import pytest

import jaxshear

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments" / "paper"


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
    for name in (
        "fig2_fig3",
        "fig4",
        "variant_square_bond",
        "variant_tilted_site",
        "variant_tilted_bond",
    ):
        ds = jaxshear.open_result(results / f"{name}.nc")
        assert ds.attrs["partial"] == 0
    # a second call finds every scene done and runs nothing
    again = subprocess.run(
        [sys.executable, str(EXPERIMENTS / "run_all.py"), "--smoke", "--out", str(results)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert again.stdout.count("done already") == 5
    proc = subprocess.run(
        [
            sys.executable,
            str(EXPERIMENTS / "make_figures.py"),
            "--results",
            str(results),
            "--docs",
            str(docs),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for png in ("fig2", "fig3a", "fig3b", "fig4", "variants", "mechanisms"):
        assert (docs / f"{png}.png").stat().st_size > 10_000, png
    claims = (docs / "claims.md").read_text()
    for claim in ("t_c1", "t_c2", "monotonically", "Houdayer-Hartmann", "tilted bond", "repel"):
        assert claim in claims, claim


def test_every_scene_file_is_valid():
    for path in sorted(EXPERIMENTS.glob("*.toml")):
        jaxshear.Scene.from_toml(path)
