"""experiments/kpz/validate.py --quick keeps away from the committed docs/kpz.* files."""

import shutil
from pathlib import Path

from repo_copy import committed_hashes, copy_of_repository, script

ROOT = Path(__file__).resolve().parent.parent


def docs_hashes(repo: Path) -> dict:
    return committed_hashes(repo, "docs")


def validate(repo: Path, *args):
    return script(repo / "experiments" / "kpz" / "validate.py", *args)


def test_quick_run_writes_into_scratch(tmp_path):
    """--quick without --out works in out/smoke/kpz/ (here: rewrites the report of a
    result placed there), never in docs/."""
    repo = copy_of_repository(tmp_path)
    before = docs_hashes(repo)
    assert "docs/kpz.json" in before
    scratch = repo / "out" / "smoke" / "kpz"
    scratch.mkdir(parents=True)
    shutil.copy(repo / "docs" / "kpz.json", scratch / "kpz.json")
    proc = validate(repo, "--quick", "--report-only")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert docs_hashes(repo) == before
    assert (scratch / "kpz.png").stat().st_size > 10_000
    assert "Johansson" in (scratch / "kpz.md").read_text()


def test_quick_run_into_docs_is_refused(tmp_path):
    repo = copy_of_repository(tmp_path)
    before = docs_hashes(repo)
    proc = validate(repo, "--quick", "--out", repo / "docs")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "--out" in proc.stderr, proc.stderr
    assert "committed results" in proc.stderr, proc.stderr
    assert docs_hashes(repo) == before
