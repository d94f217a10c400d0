"""The hierarchical experiment scripts end to end at smoke sizes (seconds), and what keeps
a smoke run away from the committed results."""

from pathlib import Path

import pytest
from repo_copy import assert_refused_in_one_line, copy_of_repository, script
from repo_copy import committed_hashes as _hashes

import jaxshear

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENTS = ROOT / "experiments" / "hierarchical"
SCENES = ("hier_b2s2", "hier_b3s2", "hier_b2s3")


def committed_hashes(repo: Path) -> dict:
    """sha256 of every file under the copy's committed results and docs folders."""
    return _hashes(repo, "experiments/hierarchical/results", "docs")


@pytest.mark.extended  # the pipeline of tests/test_paper_smoke.py on the hierarchical lattice
def test_run_all_and_make_figures_at_smoke_sizes(tmp_path):
    repo = copy_of_repository(tmp_path)
    before = committed_hashes(repo)
    assert any(k.endswith("hier_b2s2.nc") for k in before)
    assert any(k.startswith("docs/hierarchical/") for k in before)
    # no --out: a smoke run writes into out/smoke/hierarchical/ of its repository
    proc = script(repo / "experiments" / "hierarchical" / "run_all.py", "--smoke", timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert committed_hashes(repo) == before
    results = repo / "out" / "smoke" / "hierarchical"
    for name in SCENES:
        ds = jaxshear.open_result(results / f"{name}.nc")
        assert ds.attrs["partial"] == 0
        assert jaxshear.scene_of(ds).lattice == "hierarchical"
    docs = results / "docs"
    proc = script(
        repo / "experiments" / "hierarchical" / "make_figures.py",
        "--results",
        results,
        "--boot",
        "10",
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for png in ("hierarchical", "time_scale"):
        assert (docs / f"{png}.png").stat().st_size > 10_000, png
    claims = (docs / "claims.md").read_text()
    for claim in ("t/N^(1/ln 2)", "a1 t^-e1 + a2 t^-e2", "effective exponent", "(b s)^n"):
        assert claim in claims, claim
    assert committed_hashes(repo) == before


def test_smoke_run_into_committed_docs_is_refused(tmp_path):
    repo = copy_of_repository(tmp_path)
    before = committed_hashes(repo)
    docs = repo / "docs" / "hierarchical"
    proc = script(repo / "experiments" / "hierarchical" / "run_all.py", "--smoke", "--out", docs)
    assert_refused_in_one_line(proc, repo, before, ("experiments/hierarchical/results", "docs"))


def test_every_scene_file_is_valid():
    for path in sorted(EXPERIMENTS.glob("*.toml")):
        scene = jaxshear.Scene.from_toml(path)
        assert scene.lattice == "hierarchical"
