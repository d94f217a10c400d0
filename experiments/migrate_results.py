"""Rewrite result files of an older jaxshear format in the current one, in place.

    python experiments/migrate_results.py                 # the committed results
    python experiments/migrate_results.py FILE.nc ...

Each file is converted by :func:`jaxshear.files.netcdf.migrate_file`: every value and coordinate is
checked to equal the old one at the same (size, t, sample), bit for bit (NaN where NaN),
every old value off a size's own grid is checked to be NaN (so nothing is lost), and the
file written is read back and checked again. The original provenance attributes are kept
and ``history`` gets a line. A file already in the current format is left as it is.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxshear.files.netcdf import migrate_file
from jaxshear.files.provenance import FORMAT_VERSION

ROOT = Path(__file__).resolve().parent
COMMITTED = sorted([*ROOT.glob("paper/results/*.nc"), *ROOT.glob("hierarchical/results/*.nc")])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", nargs="*", type=Path, help="default: the committed results")
    args = p.parse_args(argv)
    files = args.files or COMMITTED
    for path in files:
        try:
            done = migrate_file(path)
        except (OSError, ValueError) as e:
            print(f"{path}: {e}", file=sys.stderr)
            return 1
        if done["from"] == FORMAT_VERSION:
            print(f"{path}: format {FORMAT_VERSION} already")
        else:
            print(
                f"{path}: format {done['from']} -> {done['to']}, {done['values']} values "
                "checked bit for bit, nothing lost"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
