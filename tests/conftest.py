import pytest

import jaxshear

TINY_SCENE = """\
name = "tiny"
lattice = "tilted"
disorder = "site"
sizes = [8, 12]
samples = [3, 2]
seed = 4
t_over_N = 4.0

[grid]
linear_until = 5
points_per_decade = 5

[snapshots]
t_over_N = [1.0, 4.0]
samples = [1]
"""


@pytest.fixture(scope="session")
def tiny_scene():
    return jaxshear.Scene.from_toml_string(TINY_SCENE)


@pytest.fixture(scope="session")
def tiny_result(tiny_scene):
    return jaxshear.run(tiny_scene, write=False, progress=False)
