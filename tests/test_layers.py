"""The package's modules import each other in layers, top to bottom, without cycles (every
import counted, also those inside functions), and the numerical core imports no xarray,
files or plotting."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "jaxshear"
CORE = (
    "_version",
    "rng",
    "ties",
    "options",
    "arithmetic",
    "lattice",
    "distributions",
    "observables",
    "recording",
    "transfer",
    "hierarchical",
    "thermal",
    "dynamics",
    "memory",
    "analysis",
)
EDGE = ("xarray", "netCDF4", "matplotlib", "tqdm", "tomli_w", "jaxshear.io", "jaxshear.plots")


def units() -> dict[str, list[Path]]:
    """module -> its files: a module of its own, or a subpackage (jaxshear/analysis/),
    counted as one module with the imports of all its files."""
    out = {p.stem: [p] for p in sorted(PACKAGE.glob("*.py"))}
    for d in sorted(PACKAGE.iterdir()):
        if (d / "__init__.py").is_file():
            out[d.name] = sorted(d.glob("*.py"))
    return out


def imports() -> dict[str, set[str]]:
    """module -> the jaxshear modules and third-party packages it imports."""
    graph = {}
    for name, paths in units().items():
        found = set()
        nodes = [n for path in paths for n in ast.walk(ast.parse(path.read_text()))]
        for node in nodes:
            if isinstance(node, ast.ImportFrom) and node.module:
                if node.module == "jaxshear":
                    found |= {f"jaxshear.{a.name}" for a in node.names}
                else:
                    found.add(node.module)
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
        graph[name] = found
    return graph


def internal(graph) -> dict[str, set[str]]:
    mods = set(graph)
    return {
        m: {d.split(".")[1] for d in deps if d.startswith("jaxshear.") and d.split(".")[1] in mods}
        - {m}
        for m, deps in graph.items()
    }


def test_the_extraction_sees_the_imports():
    g = internal(imports())
    assert "transfer" in g["dynamics"]
    assert "lattice" in g["transfer"]
    assert {"transfer", "ensemble"} <= g["analysis"]  # a subpackage: all its files


def test_no_import_cycles():
    g = internal(imports())
    g.pop("__init__")
    g.pop("__main__")
    state = {}

    def visit(m, path):
        if state.get(m) == "done":
            return
        assert state.get(m) != "open", f"import cycle: {' -> '.join([*path, m])}"
        state[m] = "open"
        for d in sorted(g.get(m, ())):
            if d in g:
                visit(d, [*path, m])
        state[m] = "done"

    for m in sorted(g):
        visit(m, [])


def test_the_core_imports_no_files_plots_or_xarray():
    g = imports()
    for m in CORE:
        bad = {d for d in g[m] if d.startswith(EDGE) or d.split(".")[0] in EDGE}
        assert not bad, f"jaxshear/{m}.py imports {sorted(bad)}"


def test_no_module_imports_the_package_root():
    """The root re-exports the API; a module that imports names from it (as the version
    once was) depends on every module the root imports."""
    modules = set(units())
    for m, deps in imports().items():
        rooted = {d for d in deps if d.startswith("jaxshear.") and d.split(".")[1] not in modules}
        assert not rooted, f"jaxshear/{m}.py imports {sorted(rooted)} from the package root"


# The layers, bottom to top (docs/layout.md): a module imports only from its own layer or
# those below it.
LAYERS = [
    (
        "_version",
        "rng",
        "arithmetic",
        "lattice",
        "distributions",
        "devices",
        "ties",
        "options",
        "machine",
    ),
    ("cells",),
    ("transfer", "hierarchical", "thermal"),
    ("observables", "refresh", "recording", "dynamics"),
    (
        "memory",
        "kernels",
        "autotune",
        "results",
        "hostloop",
        "keywords",
        "statics",
        "ensemble",
        "analysis",
    ),
    ("scene", "provenance", "io", "checkpoint"),
    ("planning", "reruns", "runner"),
    ("cluster", "jobqueue"),
    ("plots", "cli", "__main__", "__init__"),
]


def test_every_module_has_a_layer_and_imports_only_downwards():
    g = internal(imports())
    rank = {m: i for i, layer in enumerate(LAYERS) for m in layer}
    assert set(rank) == set(g), f"modules without a layer: {sorted(set(g) - set(rank))}"
    for m, deps in g.items():
        up = sorted(d for d in deps if rank[d] > rank[m])
        assert not up, f"jaxshear/{m}.py (layer {rank[m]}) imports {up} from above"
