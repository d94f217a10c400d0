"""Every TOML and Python example in README.md and docs/ runs, read from the files
themselves so that the examples cannot drift from the code."""

import re
import textwrap
from pathlib import Path

import pytest

import jaxshear
from jaxshear.files import scene as scene_module

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^```(\w+)[^\n]*\n(.*?)^```", re.M | re.S)


def blocks(language: str):
    """(file, line, text) of every fenced block of ``language`` in the documents."""
    out = []
    for path in DOCS:
        text = path.read_text()
        for m in FENCE.finditer(text):
            if m.group(1) == language:
                line = text[: m.start()].count("\n") + 1
                out.append((path.relative_to(ROOT), line, m.group(2)))
    return out


def test_the_documents_hold_examples():
    """The extraction finds the README's examples (so the tests below cannot pass empty)."""
    assert len(blocks("toml")) >= 1
    assert len(blocks("python")) >= 2


def is_cluster_file(text: str) -> bool:
    """A cluster file (jaxshear.dask.jobqueue) rather than a scene: it has a ``kind``."""
    import tomllib

    return "kind" in tomllib.loads(text)


@pytest.mark.parametrize(("path", "line", "text"), blocks("toml"), ids=lambda v: str(v))
def test_every_toml_example_is_a_valid_scene_or_cluster_file(path, line, text):
    import tomllib

    data = tomllib.loads(text)
    if is_cluster_file(text):
        from jaxshear.dask.jobqueue import ClusterSpec

        spec = ClusterSpec.from_dict(data)
        for key, value in data.items():
            if not isinstance(value, dict):
                got = getattr(spec, key)
                assert got == value or list(got) == value, (path, line, key)
        return
    scene = jaxshear.Scene.from_toml_string(text)
    # every key in the example is the scene's, at the level it was written for
    for key, value in data.items():
        if not isinstance(value, dict):
            got = getattr(scene, key)
            assert got == value or list(got) == value or got == tuple(value), (path, line, key)


def test_the_scene_module_docstring_example_is_a_valid_scene():
    doc = scene_module.__doc__
    example = doc[doc.index("::\n") + 3 : doc.index("Rounding rule")]
    jaxshear.Scene.from_toml_string(textwrap.dedent(example))


def test_every_python_example_runs(tmp_path, monkeypatch):
    """The Python examples run in order in a fresh folder that holds the TOML examples
    as ``<name>.toml`` (the API example reads the scene file shown above it)."""
    monkeypatch.chdir(tmp_path)
    for _, _, text in blocks("toml"):
        if is_cluster_file(text):
            continue
        name = jaxshear.Scene.from_toml_string(text).name
        (tmp_path / f"{name}.toml").write_text(text)
    for path, line, text in blocks("python"):
        namespace = {"__name__": f"example_{path}_{line}"}
        try:
            exec(compile(text, f"{path}:{line}", "exec"), namespace)
        except Exception as e:
            pytest.fail(f"the example at {path}:{line} fails: {type(e).__name__}: {e}")


LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
LINK_DEFINITION = re.compile(r"^\s*\[[^\]]+\]:\s*<?(\S+?)>?(?:\s|$)", re.M)
CODE = re.compile(r"^```.*?^```|`[^`\n]*`", re.M | re.S)
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)


def relative_links(path: Path) -> list[str]:
    """The relative link targets of a markdown file (inline, image and reference links;
    not inside code), without external ones (with a scheme)."""
    text = CODE.sub("", path.read_text())
    targets = LINK.findall(text) + LINK_DEFINITION.findall(text)
    return [t for t in targets if not re.match(r"[A-Za-z][A-Za-z0-9+.-]*:", t)]


def anchors(path: Path) -> set[str]:
    """GitHub's anchors of a markdown file's headings: lower case, punctuation but - and _
    dropped, spaces as -, repeats numbered."""
    seen: dict[str, int] = {}
    out = set()
    for title in HEADING.findall(CODE.sub("", path.read_text())):
        slug = re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def test_the_documents_hold_relative_links():
    """The extraction finds the README's links to docs/ (so the test below cannot pass
    empty)."""
    links = relative_links(ROOT / "README.md")
    assert "docs/paper/fig2.png" in links
    assert sum(t.startswith("docs/") for t in links) >= 10


def test_every_relative_link_resolves():
    """Every relative link in README.md and docs/ names a file that exists, and an
    anchor (#...) into a markdown file names one of its headings."""
    broken = []
    for path in DOCS:
        for target in relative_links(path):
            file, _, anchor = target.partition("#")
            dest = (path.parent / file).resolve() if file else path
            where = f"{path.relative_to(ROOT)} -> {target}"
            if not dest.is_file():
                broken.append(f"{where} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                broken.append(f"{where} (no such heading in {dest.name})")
    assert not broken, "broken links:\n" + "\n".join(broken)
