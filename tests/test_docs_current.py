"""The machine-written result documents are up to date: each script that writes them runs
on the committed results (text only, no figures) and must reproduce the committed files
byte for byte (docs/paper, docs/hierarchical, docs/aging)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

SCRIPTS = [
    ("experiments/paper/make_figures.py", "docs/paper", ("README.md", "claims.md")),
    ("experiments/hierarchical/make_figures.py", "docs/hierarchical", ("README.md", "claims.md")),
    ("experiments/aging/analyze.py", "docs/aging", ("README.md",)),
]


def _module(path: Path):
    spec = importlib.util.spec_from_file_location(f"_docs_{path.parent.name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(("script", "docs", "files"), SCRIPTS, ids=[s[1] for s in SCRIPTS])
def test_machine_written_documents_are_up_to_date(tmp_path, script, docs, files):
    module = _module(ROOT / script)
    results = ROOT / Path(script).parent / "results"
    assert module.main(["--results", str(results), "--docs", str(tmp_path), "--no-figures"]) == 0
    for name in files:
        written = (tmp_path / name).read_text()
        committed = (ROOT / docs / name).read_text()
        assert written == committed, (
            f"{docs}/{name} is out of date: run python {script} (it writes the documents "
            "from the committed results)"
        )
