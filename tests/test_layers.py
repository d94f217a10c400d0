"""The package's subpackages import each other in layers, top to bottom, its modules without
cycles (every import counted, also those inside functions), and the numerical core imports
no xarray, files or plotting."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "jaxshear"

# The subpackages, bottom to top (docs/layout.md): a module imports only from its own
# subpackage or those below it. The root holds the API (__init__), the command line (cli,
# above the Dask layer it drives) and the version.
LAYERS = [
    ("_version", "core"),
    ("bands",),
    ("dynamics",),
    ("ensemble", "analysis"),
    ("files",),
    ("runs",),
    ("dask",),
    ("cli", "__main__", "__init__"),
]
# the numerical core: no xarray, result files or plotting
CORE = ("_version", "core", "bands", "dynamics", "ensemble", "analysis")
EDGE = (
    "xarray",
    "netCDF4",
    "matplotlib",
    "tqdm",
    "tomli_w",
    "jaxshear.files",
    "jaxshear.runs",
    "jaxshear.dask",
)
SUBPACKAGES = sorted(
    d.name for d in PACKAGE.iterdir() if (d / "__init__.py").is_file() and d.name != "analysis"
)


def units() -> dict[str, list[Path]]:
    """unit -> its files: "pkg.module" for each module of a subpackage ("pkg.__init__" for
    its __init__), a root module by its name, and the analysis subpackage and a nested
    package (dynamics/observables/) as one unit each (their files import one another)."""
    out = {p.stem: [p] for p in sorted(PACKAGE.glob("*.py"))}
    for name in SUBPACKAGES:
        for p in sorted((PACKAGE / name).glob("*.py")):
            out[f"{name}.{p.stem}"] = [p]
        for sub in sorted((PACKAGE / name).iterdir()):  # a nested package: one unit
            if (sub / "__init__.py").is_file():
                out[f"{name}.{sub.name}"] = sorted(sub.glob("*.py"))
    out["analysis"] = sorted((PACKAGE / "analysis").glob("*.py"))
    return out


def _unit_of(module: str, names=()) -> set[str]:
    """The units a ``from module import names`` (or ``import module``) reads."""
    parts = module.split(".")
    if parts[0] != "jaxshear":
        return set()
    if len(parts) == 1:  # from jaxshear import X: a subpackage, or the root's API
        out = set()
        for n in names:
            if n in SUBPACKAGES:
                out.add(f"{n}.__init__")
            elif n == "analysis":
                out.add("analysis")
            elif (PACKAGE / f"{n}.py").is_file():
                out.add(n)
            else:
                out.add("__init__")
        return out
    if parts[1] == "analysis":
        return {"analysis"}
    if parts[1] not in SUBPACKAGES:
        return {parts[1]}
    if len(parts) >= 3:
        return {f"{parts[1]}.{parts[2]}"}
    pkg = PACKAGE / parts[1]
    return {
        f"{parts[1]}.{n}"
        if (pkg / f"{n}.py").is_file() or (pkg / n / "__init__.py").is_file()
        else f"{parts[1]}.__init__"
        for n in (names or ["__init__"])
    }


def imports() -> dict[str, set[str]]:
    """unit -> the third-party modules it imports (and every jaxshear module path)."""
    graph = {}
    for name, paths in units().items():
        found = set()
        nodes = [n for path in paths for n in ast.walk(ast.parse(path.read_text()))]
        for node in nodes:
            if isinstance(node, ast.ImportFrom) and node.module:
                found.add(node.module)
                if node.module == "jaxshear":
                    found |= {f"jaxshear.{a.name}" for a in node.names}
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
        graph[name] = found
    return graph


def internal() -> dict[str, set[str]]:
    """unit -> the jaxshear units it imports (not itself)."""
    graph = {}
    for name, paths in units().items():
        deps = set()
        nodes = [n for path in paths for n in ast.walk(ast.parse(path.read_text()))]
        for node in nodes:
            if isinstance(node, ast.ImportFrom) and node.module:
                deps |= _unit_of(node.module, [a.name for a in node.names])
            elif isinstance(node, ast.Import):
                for a in node.names:
                    deps |= _unit_of(a.name)
        graph[name] = deps - {name}
    return graph


def package_of(unit: str) -> str:
    return unit.split(".")[0]


def test_the_extraction_sees_the_imports():
    g = internal()
    assert "bands.transfer" in g["dynamics.model"]
    assert "core.lattice" in g["bands.transfer"]
    assert {"ensemble.fields", "ensemble.simulation"} <= g["analysis"]  # all its files
    assert "dynamics.__init__" in g["ensemble.kernels"]  # from jaxshear import dynamics
    assert "dynamics.observables" in g["dynamics.model"]  # a nested package: one unit


def test_no_import_cycles():
    g = internal()
    for root in ("__init__", "__main__"):
        g.pop(root)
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
    for m, deps in g.items():
        if package_of(m) not in CORE:
            continue
        bad = {d for d in deps if d.startswith(EDGE) or d.split(".")[0] in EDGE}
        assert not bad, f"jaxshear unit {m} imports {sorted(bad)}"


def test_no_module_imports_the_package_root():
    """The root re-exports the API; a module that imports names from it (as the version
    once was) depends on every module the root imports."""
    for m, deps in internal().items():
        assert "__init__" not in deps, f"jaxshear unit {m} imports from the package root"


def test_every_subpackage_has_a_layer_and_imports_only_downwards():
    g = internal()
    rank = {p: i for i, layer in enumerate(LAYERS) for p in layer}
    packages = {package_of(m) for m in g}
    assert packages == set(rank), f"without a layer: {sorted(packages ^ set(rank))}"
    for m, deps in g.items():
        up = sorted(d for d in deps if rank[package_of(d)] > rank[package_of(m)])
        assert not up, f"jaxshear unit {m} (layer {rank[package_of(m)]}) imports {up} from above"
