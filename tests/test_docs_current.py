"""The machine-written result documents are up to date: each script that writes them runs
on the committed results (text only, no figures, each in a process of its own) and must
reproduce the committed files byte for byte (docs/paper, docs/hierarchical, docs/aging,
docs/temperature/precision.md, and the pages of issue 28's studies: docs/temperature,
docs/jumps, docs/aging/long.md, docs/hierarchical/late.md, docs/ages)."""

from pathlib import Path

import pytest
from repo_copy import script

ROOT = Path(__file__).resolve().parent.parent

# the default suite checks docs/temperature/precision.md (1 s); docs/paper (11-13 s), the
# longer analyses of docs/hierarchical and docs/aging (17 s and 44 s on a 2-core AMD EPYC:
# their split-half nulls and exponent bootstraps) and issue 28's pages run in .ci/run's
# extended pass
SCRIPTS = [
    pytest.param(
        "experiments/paper/make_figures.py",
        "docs/paper",
        ("README.md", "claims.md"),
        marks=pytest.mark.extended,
    ),
    pytest.param(
        "experiments/hierarchical/make_figures.py",
        "docs/hierarchical",
        ("README.md", "claims.md"),
        marks=pytest.mark.extended,
    ),
    pytest.param(
        "experiments/aging/analyze.py", "docs/aging", ("README.md",), marks=pytest.mark.extended
    ),
    # the Gibbs band's gaps, precision and cost (1 s)
    ("experiments/temperature/analyze_costs.py", "docs/temperature", ("precision.md",)),
    pytest.param(
        "experiments/temperature/analyze_paired.py",
        "docs/temperature",
        ("README.md",),
        marks=pytest.mark.extended,
    ),
    pytest.param(
        "experiments/hierarchical/analyze_late.py",
        "docs/hierarchical",
        ("late.md",),
        marks=pytest.mark.extended,
    ),
    # issue 28's pages (no figures; 6 s and 24 s)
    pytest.param(
        "experiments/jumps/analyze.py", "docs/jumps", ("README.md",), marks=pytest.mark.extended
    ),
    pytest.param(
        "experiments/aging/analyze_long.py",
        "docs/aging",
        ("long.md",),
        marks=pytest.mark.extended,
    ),
    # the age maps: cluster nulls and the shuffled-field canyon (about 20 s)
    pytest.param(
        "experiments/ages/analyze.py", "docs/ages", ("README.md",), marks=pytest.mark.extended
    ),
]
# scripts that make no figures
NO_FIGURES = (
    "analyze_long.py",
    "jumps/analyze.py",
    "analyze_costs.py",
    "analyze_paired.py",
    "analyze_late.py",
    "ages/analyze.py",
)


@pytest.mark.parametrize(
    ("path", "docs", "files"),
    SCRIPTS,
    ids=[
        (s.values if hasattr(s, "values") else s)[1]
        + ("/" + (s.values if hasattr(s, "values") else s)[2][0])
        for s in SCRIPTS
    ],
)
def test_machine_written_documents_are_up_to_date(tmp_path, path, docs, files):
    results = ROOT / Path(path).parent / "results"
    flags = () if path.endswith(NO_FIGURES) else ("--no-figures",)
    proc = script(ROOT / path, "--results", results, "--docs", tmp_path, *flags)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in files:
        written = (tmp_path / name).read_text()
        committed = (ROOT / docs / name).read_text()
        assert written == committed, (
            f"{docs}/{name} is out of date: run python {path} (it writes the documents "
            "from the committed results)"
        )
