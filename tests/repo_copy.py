"""Helpers of the experiment-script tests: a copy of the experiments and docs/ to run
scripts in, hashes of its committed files, and running a script."""

import hashlib
import shutil
from pathlib import Path

from conftest import python

ROOT = Path(__file__).resolve().parent.parent


def copy_of_repository(tmp_path: Path) -> Path:
    """The experiment scripts, their committed results and docs/, in a folder of their own
    (so that a script that writes where it should not damages only the copy)."""
    repo = tmp_path / "repo"
    leftovers = shutil.ignore_patterns("__pycache__", "*.ckpt", ".*.lock", "*.N*.nc", "*.log")
    shutil.copytree(ROOT / "experiments", repo / "experiments", ignore=leftovers)
    shutil.copytree(ROOT / "docs", repo / "docs", ignore=leftovers)
    return repo


def committed_hashes(repo: Path, *folders: str) -> dict:
    """sha256 of every file under the copy's ``folders`` (relative to the copy)."""
    return {
        str(p.relative_to(repo)): hashlib.sha256(p.read_bytes()).hexdigest()
        for folder in folders
        for p in sorted((repo / folder).rglob("*"))
        if p.is_file()
    }


def script(path: Path, *args, timeout=300):
    """Run the script at path with args to its end (see conftest.python)."""
    return python(path, *args, timeout=timeout)


def assert_refused_in_one_line(proc, repo: Path, before: dict, folders) -> None:
    """A script refused to write into a committed folder: exit 2, one line naming --out
    and the rule, nothing started, every committed file unchanged."""
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "--out" in proc.stderr, proc.stderr
    assert "committed results" in proc.stderr, proc.stderr
    assert "starting" not in proc.stdout
    assert committed_hashes(repo, *folders) == before
