"""CF compliance of jaxshear result files, checked with the CF checker (cfchecker).

    pip install cfchecker            # needs the UDUNITS-2 C library:
    apt-get install libudunits2-0    # (Debian; cfchecker loads it with ctypes)
    python experiments/check_cf.py   # small results of every lattice and disorder,
                                     # then the committed results
    python experiments/check_cf.py FILE.nc ...

Writes a small result of each lattice and disorder (every observable where it is defined,
with snapshots) to a temporary folder, runs the checker on each of them and on the given
files (default: the committed results of experiments/paper and experiments/hierarchical),
checking against the CF version the file's ``Conventions`` names, and prints the number
of errors and warnings per file, with every message that is not information. Exit status
1 if any file has an error.

The checker reads the CF standard-name, area-type and region tables from the web by
default; this script runs offline and hands it empty tables instead. jaxshear files use
no ``standard_name``, ``area_type`` or region names (no standard name fits these
quantities), so the tables are not consulted; an empty table would make any such name an
error, never hide one.
"""

from __future__ import annotations

import argparse
import contextlib
import io as stdio
import tempfile
from pathlib import Path

import jaxshear
from jaxshear.files.netcdf import write_netcdf

HERE = Path(__file__).resolve().parent
COMMITTED = sorted([*HERE.glob("paper/results/*.nc"), *HERE.glob("hierarchical/results/*.nc")])
TABLES = {
    "cfStandardNamesXML": "<standard_name_table><version_number>none</version_number>"
    "<last_modified>none</last_modified></standard_name_table>",
    "cfAreaTypesXML": "<area_type_table><version_number>none</version_number>"
    "<date>none</date></area_type_table>",
    "cfRegionNamesXML": "<standardized_region_list><version_number>none</version_number>"
    "<date>none</date></standardized_region_list>",
}


def scenes():
    """One small scene per lattice and disorder."""
    all_obs = jaxshear.OBSERVABLES
    base = {"samples": 3, "steps": 40, "snapshots": {"steps": [10, 40], "samples": [0]}}
    for lattice, disorder, sizes in (
        ("square", "site", (8, 12)),
        ("square", "bond", (8, 12)),
        ("tilted", "site", (8, 12)),
        ("tilted", "bond", (8, 12)),
        ("hierarchical", "bond", (4, 8)),
    ):
        names = [n for n, o in all_obs.items() if o.lattices is None or lattice in o.lattices]
        yield jaxshear.Scene(
            name=f"cf_{lattice}_{disorder}",
            lattice=lattice,
            disorder=disorder,
            sizes=sizes,
            observables=names,
            **base,
        )


def check(path: Path, tables: dict) -> dict:
    """Errors and warnings of one file: {"ERROR": [...], "WARN": [...], ...}."""
    from cfchecker.cfchecks import CFChecker, CFVersion, FatalCheckerError

    # an empty version: check against the version the file's Conventions name
    checker = CFChecker(version=CFVersion(), silent=True, **tables)
    out = stdio.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(FatalCheckerError):
        checker.checker(str(path))  # a fatal error is in the results too
    found = {"FATAL": [], "ERROR": [], "WARN": [], "INFO": []}
    results = checker.all_results[str(path)]
    for where, res in [("global", results["global"]), *results["variables"].items()]:
        for category, messages in found.items():
            messages.extend(f"{where}: {m}" for m in res.get(category, []))
    found["VERSION"] = results["global"].get("VERSION", [])
    return found


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", nargs="*", type=Path, help="default: the committed results")
    args = p.parse_args(argv)
    try:
        import cfchecker.cfchecks  # noqa: F401
    except (ImportError, OSError) as e:
        print(f"the CF checker cannot run here: {e} (see this script's docstring)")
        return 2
    status = 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        tables = {}
        for key, text in TABLES.items():
            tables[key] = str(tmp / f"{key}.xml")
            Path(tables[key]).write_text(f'<?xml version="1.0"?>\n{text}\n')
        paths = []
        for scene in scenes():
            path = tmp / f"{scene.name}.nc"
            write_netcdf(
                jaxshear.run(scene, write=False, execution=jaxshear.Execution(progress=False)), path
            )
            paths.append(path)
        paths += args.files or COMMITTED
        print(f"cfchecker {cfchecker_version()}, offline (empty name tables)")
        for path in paths:
            found = check(path, tables)
            errors = len(found["FATAL"]) + len(found["ERROR"])
            version = next((v for v in found["VERSION"] if "Checking against" in v), "")
            print(
                f"{path.name}: {errors} errors, {len(found['WARN'])} warnings, "
                f"{len(found['INFO'])} information ({version.removeprefix('Checking against ')})"
            )
            for m in found["FATAL"] + found["ERROR"] + found["WARN"]:
                print(f"    {m}")
            status |= errors > 0
    return int(status)


def cfchecker_version() -> str:
    from cfchecker.cfchecks import __version__

    return __version__


if __name__ == "__main__":
    raise SystemExit(main())
