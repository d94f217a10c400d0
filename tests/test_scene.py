"""Scenes: validation before compiling (one clear error each), TOML round trip."""

import jax
import pytest

import jaxshear
from jaxshear import Scene, SceneError, Snapshots
from jaxshear.files.tables import steps_of

BASE = 'name = "x"\nsizes = [8, 16]\nsamples = [4, 2]\nsteps = 50\n'


def scene(extra="", base=BASE):
    return Scene.from_toml_string(base + extra)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (BASE + "sizez = [3]\n", r"scene: unknown key 'sizez' \(known: name, lattice"),
        (BASE + "[grid]\nfoo = 1\n", r"grid: unknown key 'foo'"),
        (BASE + "[snapshots]\nstep = [1]\n", r"snapshots: unknown key 'step'"),
        ('sizes = [8]\nsteps = "long"\n', r"steps must be an integer, got 'long'"),
        ("sizes = [8]\nsteps = 5\nseed = 1.5\n", r"seed must be an integer, got 1.5"),
        ("sizes = [8]\nsteps = 5\nlattice = 3\n", r"lattice must be a string, got 3"),
        ("sizes = 8\nsteps = 5\n", r"sizes must be a list, got 8"),
        ("sizes = [2]\nsteps = 5\n", r"sizes\[0\] must be >= 3 on the square lattice, got 2"),
        (
            'lattice = "tilted"\nsizes = [8, 2]\nsteps = 5\n',
            r"sizes\[1\] must be >= 4 on the tilted lattice, got 2",
        ),
        (
            'lattice = "tilted"\nsizes = [8, 33]\nsteps = 5\n',
            r"sizes\[1\] must be even on the tilted lattice \(W even\), got 33",
        ),
        ('lattice = "hex"\nsizes = [8]\nsteps = 5\n', r"lattice must be one of"),
        ("sizes = [8]\nsteps = 5\nsamples = 0\n", r"samples must be >= 1, got 0"),
        ("sizes = [8, 9]\nsteps = 5\nsamples = [3, -1]\n", r"samples\[1\] must be >= 1, got -1"),
        (
            "sizes = [8, 9]\nsteps = 5\nsamples = [3]\n",
            r"samples must be one number or one per size \(2\), got \[3\]",
        ),
        ("sizes = [8]\nsteps = -4\n", r"steps must be >= 0, got -4"),
        ("sizes = [8]\nt_over_N = -1.0\n", r"t_over_N must be a finite number >= 0.0, got -1.0"),
        ("sizes = [8]\n", r"exactly one of them must be given"),
        ("sizes = [8]\nsteps = 5\nt_over_N = 1.0\n", r"exactly one of them must be given"),
        (
            BASE + "[snapshots]\nsteps = [51]\n",
            r"snapshots must lie within the run \(size 8 runs 50 steps\), got 51",
        ),
        (
            "sizes = [8, 16]\nt_over_N = 2.0\n[snapshots]\nt_over_N = [2.1]\n",
            r"snapshots must lie within the run \(size 8 runs 16 steps\), got 17",
        ),
        (
            BASE + "[snapshots]\nsteps = [5]\nsamples = [3]\n",
            r"snapshots.samples must be < samples \(2\) for size 16, got 3",
        ),
        (
            BASE + "[snapshots]\nsteps = [5]\nt_over_N = [1.0]\n",
            r"snapshots must give steps or t_over_N, not both",
        ),
        (
            BASE + 'observables = ["mean_density", "density"]\n',
            r"observables\[1\] must be one of \('mean_density', 'hamming_distance', "
            r"'band_density', .*\), got 'density'",
        ),
        (BASE + 'arithmetic = "float16"\n', r"arithmetic must be one of"),
        (
            BASE + 'arithmetic = "float32"\nbits = 24\n',
            r"bits must be between 1 and 23 in float32 mode, got 24",
        ),
        (
            "sizes = [65536]\nsteps = 1\nbits = 32\n",
            r"^a lattice of 4294967296 cells at bits=32 could overflow the int64 "
            r"running total .*use bits <= 31, .*\(at size 65536\)$",
        ),
        (
            BASE + '[initial]\nfamily = "exponential"\ncap = 1e12\n',
            r"^initial.cap = 1000000000000.0 \(exponential\) puts the densities up to level "
            r"1.05e\+18 at bits=20: a lattice of \d+ cells could overflow the int64 running total",
        ),
        (
            BASE + '[initial]\nfamily = "gauss"\n',
            r"initial.family must be one of \('uniform', 'exponential', .*\), got 'gauss'",
        ),
        ('name = "a/b"\nsizes = [8]\nsteps = 1\n', r"name must be a non-empty string without"),
        ("sizes = [8\n", r"scene is not valid TOML"),
    ],
)
def test_bad_scenes_get_one_clear_error(text, match):
    with pytest.raises(SceneError, match=match):
        Scene.from_toml_string(text)


def test_missing_scene_file():
    with pytest.raises(SceneError, match=r"scene file 'nope.toml' does not exist"):
        Scene.from_toml("nope.toml")


def test_errors_come_before_any_compilation():
    compiles = []

    def listener(name, *_, **__):
        compiles.append(name)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        with pytest.raises(SceneError):
            Scene(sizes=(17, 19), samples=(2, 0), steps=3)
        with pytest.raises(SceneError):
            Scene(sizes=(4096,), steps=10, arithmetic="float32", bits=30)
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert compiles == []


def test_nested_tables_may_be_given_as_dicts():
    s = Scene(sizes=(8,), steps=5, snapshots={"steps": [2]}, grid={"linear_until": 3})
    assert s.snapshots == Snapshots(steps=(2,))
    assert s.grid.linear_until == 3
    with pytest.raises(SceneError, match=r"snapshots: unknown key 'step'"):
        Scene(sizes=(8,), steps=5, snapshots={"step": [2]})


def test_toml_round_trip_and_python_construction_agree(tmp_path):
    s = scene(
        'seed = 7\nobservables = ["band_density"]\n[snapshots]\nt_over_N = [0.5, 2.0]\n'
        "samples = [1, 0]\n[grid]\npoints_per_decade = 7\n"
    )
    assert Scene.from_toml_string(s.to_toml()) == s
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    assert Scene.from_toml(path) == s
    py = Scene(
        name="x",
        sizes=[8, 16],
        samples=[4, 2],
        steps=50,
        seed=7,
        observables=["band_density"],
        snapshots=Snapshots(t_over_N=[0.5, 2.0], samples=[1, 0]),
        grid=jaxshear.Grid(points_per_decade=7),
    )
    assert py == s
    assert s.samples == (4, 2)
    assert s.steps_per_size == (50, 50)
    assert s.snapshots.steps_for(16) == (8, 32)


def test_t_over_n_rounding_rule():
    assert steps_of(2.5, 3) == 8  # 7.5 rounds up
    assert steps_of(0.1, 30) == 3  # 3.0000000000000004
    assert steps_of(1 / 3, 3) == 1
    s = Scene(sizes=(8, 20), t_over_N=2.5)
    assert s.steps_per_size == (20, 50)
    assert list(s.time_grid(20)[-2:]) == [40, 50]


def test_default_scene_is_valid_and_serialises():
    s = jaxshear.default_scene()
    assert Scene.from_toml_string(s.to_toml()) == s
    assert s.output_path.name == "default.nc"
