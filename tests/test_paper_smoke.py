"""The paper's experiment scripts end to end at smoke sizes (seconds), and what keeps a
smoke run away from the committed results."""

import importlib.util
from pathlib import Path

import pytest
from repo_copy import assert_refused_in_one_line, copy_of_repository, script
from repo_copy import committed_hashes as _hashes

import jaxshear
from jaxshear.runs.runner import Checkpointing

ROOT = Path(__file__).resolve().parent.parent
EXPERIMENTS = ROOT / "experiments" / "paper"
SCENES = ("fig2_fig3", "fig4", "variant_square_bond", "variant_tilted_site", "variant_tilted_bond")


def committed_hashes(repo: Path) -> dict:
    """sha256 of every file under the copy's committed results and docs folders."""
    return _hashes(repo, "experiments/paper/results", "docs")


@pytest.mark.slow
def test_run_all_and_make_figures_at_smoke_sizes(tmp_path):
    repo = copy_of_repository(tmp_path)
    before = committed_hashes(repo)
    assert any(k.endswith("fig2_fig3.nc") for k in before)
    assert any(k.startswith("docs/paper/") for k in before)
    run_all = repo / "experiments" / "paper" / "run_all.py"
    # no --out: a smoke run writes into out/smoke/paper/ of the repository it belongs to
    proc = script(run_all, "--smoke", timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert committed_hashes(repo) == before
    results = repo / "out" / "smoke" / "paper"
    for name in SCENES:
        ds = jaxshear.open_result(results / f"{name}.nc")
        assert ds.attrs["partial"] == 0
        assert (
            jaxshear.scene_of(ds).sizes
            != jaxshear.Scene.from_toml(EXPERIMENTS / f"{name}.toml").sizes
        )
    # a second call finds every scene done and runs nothing
    again = script(run_all, "--smoke")
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count("done already") == 5
    docs = results / "docs"
    proc = script(repo / "experiments" / "paper" / "make_figures.py", "--results", results)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for png in ("fig2", "fig3a", "fig3b", "fig4", "variants", "mechanisms"):
        assert (docs / f"{png}.png").stat().st_size > 10_000, png
    claims = (docs / "claims.md").read_text()
    for claim in ("t_c1", "t_c2", "monotonically", "Houdayer-Hartmann", "tilted bond", "repel"):
        assert claim in claims, claim
    assert committed_hashes(repo) == before


def test_smoke_run_into_committed_results_is_refused(tmp_path):
    repo = copy_of_repository(tmp_path)
    before = committed_hashes(repo)
    results = repo / "experiments" / "paper" / "results"
    proc = script(repo / "experiments" / "paper" / "run_all.py", "--smoke", "--out", results)
    assert_refused_in_one_line(proc, repo, before, ("experiments/paper/results", "docs"))


def test_checkpoint_of_another_scene_is_one_line_error(tmp_path, tiny_scene):
    """A real run finding, beside an output it has to make, the checkpoint of another
    scene (a stopped run of other sizes) says so in one line and leaves it alone."""
    out = tmp_path / "results"
    jaxshear.run(
        tiny_scene.replace(sizes=(8,), samples=(1,), snapshots={}, t_over_N=1.0),
        output=out / "fig4.nc",
        checkpoint=Checkpointing(every_chunks=1, every_minutes=None),
        stop=lambda: True,
        execution=jaxshear.Execution(chunk=4),
    )
    manifest = out / "fig4.nc.ckpt" / "manifest.json"
    assert manifest.exists()
    kept = manifest.read_bytes()
    proc = script(EXPERIMENTS / "run_all.py", "--only", "fig4", "--out", out)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "fig4" in lines[0], proc.stderr
    assert str(out / "fig4.nc.ckpt") in lines[0]
    assert manifest.read_bytes() == kept


def test_figures_of_other_results_stay_out_of_committed_docs(tmp_path, capsys):
    """make_figures' output folder: docs/paper/ for the committed results only; the
    figures of any other results (a smoke run's) go beside them, and never into docs/."""
    spec = importlib.util.spec_from_file_location(
        "experiment_scenes", ROOT / "experiments" / "scenes.py"
    )
    scenes = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(scenes)
    committed = ROOT / "experiments" / "paper" / "results"
    assert scenes.figures_output(committed, None, "paper") == ROOT / "docs" / "paper"
    smoke = tmp_path / "out" / "smoke" / "paper"
    assert scenes.figures_output(smoke, None, "paper") == smoke / "docs"
    assert scenes.figures_output(smoke, tmp_path / "figures", "paper") == tmp_path / "figures"
    for docs in (ROOT / "docs" / "paper", ROOT / "docs", committed):
        with pytest.raises(SystemExit) as refused:
            scenes.figures_output(smoke, docs, "paper")
        assert refused.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert "--docs" in err, err
        assert "committed results" in err, err


def test_every_scene_file_is_valid():
    for path in sorted(EXPERIMENTS.glob("*.toml")):
        jaxshear.Scene.from_toml(path)
