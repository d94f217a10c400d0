"""The golden scenes: small runs of every lattice, disorder, arithmetic mode, objective, end
condition and law, whose results are committed beside this file (``NAME.nc``) and must be
reproduced bit for bit by every later version of jaxshear (tests/test_golden.py).

    python tests/golden/scenes.py        # (re)write the golden files: only on purpose

Rewriting them is a change of results: say why in the commit.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

SCENES = {
    "square_site_exact": """
sizes = [8, 12]
samples = [3, 2]
seed = 21
steps = 70
observables = ["mean_density", "hamming_distance", "band_density", "band_jump",
               "band_displacement", "band_hash"]
[grid]
linear_until = 6
points_per_decade = 5
[snapshots]
steps = [0, 17, 70]
samples = [0, 1]
""",
    "square_bond_float32": """
disorder = "bond"
sizes = [8]
samples = 3
seed = 22
steps = 50
arithmetic = "float32"
bits = 16
observables = ["mean_density", "hamming_distance", "band_density", "band_hash"]
[snapshots]
steps = [50]
samples = [2]
""",
    "tilted_site_float64_max": """
lattice = "tilted"
sizes = [8, 10]
samples = 2
seed = 23
steps = 40
arithmetic = "float64"
objective = "max"
observables = ["mean_density", "hamming_distance", "band_density", "band_jump", "band_hash"]
[initial]
family = "exponential"
rate = 2.0
cap = 8.0
[refresh]
family = "exponential"
rate = 2.0
cap = 8.0
""",
    "tilted_bond_fixed_ends": """
lattice = "tilted"
disorder = "bond"
sizes = [8]
samples = 3
seed = 24
steps = 45
start_row = 2
end_row = 5
observables = ["mean_density", "hamming_distance", "band_density", "band_displacement",
               "band_hash"]
[snapshots]
steps = [45]
samples = [0]
""",
    "square_site_point_to_line_discrete": """
sizes = [9]
samples = 3
seed = 25
steps = 40
start_row = 4
[initial]
family = "discrete"
values = [0.0, 0.25, 1.0]
probabilities = [0.5, 0.3, 0.2]
[refresh]
family = "discrete"
values = [0.0, 1.0]
probabilities = [0.7, 0.3]
""",
    "square_bond_geometric_max": """
disorder = "bond"
sizes = [6]
samples = 2
seed = 26
steps = 30
objective = "max"
observables = ["mean_density", "band_density", "band_hash"]
[initial]
family = "geometric"
q = 0.5
cap = 40
[refresh]
family = "geometric"
q = 0.5
cap = 40
""",
    "hierarchical_b2s2": """
lattice = "hierarchical"
disorder = "bond"
sizes = [4, 8]
samples = [3, 2]
seed = 27
t_over_N = 6.0
observables = ["mean_density", "hamming_distance", "band_density", "band_hash"]
[snapshots]
t_over_N = [0.5, 6.0]
samples = [1]
""",
    "hierarchical_b3s2_float32": """
lattice = "hierarchical"
disorder = "bond"
branches = 3
sizes = [4]
samples = 3
seed = 28
steps = 30
arithmetic = "float32"
[initial]
family = "quantiles"
values = [0.1, 0.2, 0.6, 0.9]
[refresh]
family = "quantiles"
values = [0.1, 0.2, 0.6, 0.9]
""",
    "statics": """
sizes = [8, 16]
samples = 5
seed = 29
steps = 0
observables = ["band_density", "band_displacement", "band_hash"]
""",
}


def scene(name: str):
    import jaxshear

    return jaxshear.Scene.from_toml_string(f'name = "{name}"\n' + SCENES[name])


def main() -> int:
    import jaxshear

    for name in SCENES:
        path = HERE / f"{name}.nc"
        jaxshear.run(scene(name), output=path, force=True, checkpoint=False)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
