"""The band at T > 0 (issue 17, statics): log Z against the brute-force sum over every
spanning path, sampled path frequencies against the exact Gibbs probabilities (chi-square),
the limits T -> 0 and T -> infinity, and the hard cases."""

import math
from collections import Counter

import numpy as np
import pytest
import reference as ref
from conftest import VARIANTS, StopAfter, assert_same_dataset, simulate_kw
from scipy import stats

import jaxshear
from jaxshear.core.lattice import Lattice
from jaxshear.runs.merging import merge
from jaxshear.runs.runner import Checkpointing, run

ALPHA = 1e-3  # significance level of the chi-square tests (fixed seeds: deterministic)


def brute_force(field, lattice, disorder, temperature, objective="min", start=None, end=None):
    """{(rows, ks): energy} of every path with the given ends, and log Z."""
    length = field.shape[0] + (1 if disorder == "bond" else 0)
    width = field.shape[1]
    energies = {}
    for rows, ks in ref.all_paths(lattice, length, width):
        if (start is not None and rows[0] != start) or (end is not None and rows[-1] != end):
            continue
        energies[(rows, ks)] = float(ref.path_energy(field, lattice, disorder, rows, ks))
    sign = 1.0 if objective == "max" else -1.0
    e = np.array(list(energies.values()))
    a = sign * e / temperature
    log_z = float(a.max() + np.log(np.sum(np.exp(a - a.max()))))
    return energies, log_z


def field_of(lattice, disorder, length, width, seed):
    lat = Lattice(lattice, disorder, length, width)
    f = np.random.default_rng(seed).random(lat.public_shape)
    return np.where(lat.valid_mask(), f, np.nan) if disorder == "site" else f


@pytest.mark.parametrize(("lattice", "disorder"), VARIANTS)
def test_log_z_is_the_sum_over_every_path(lattice, disorder):
    length, width = 4, 4
    f = field_of(lattice, disorder, length, width, 3)
    f = np.nan_to_num(f)  # off-lattice tilted sites are ignored by both
    start = 0
    cases = [
        (0.05, "min", None, None),
        (0.7, "min", None, None),
        (3.0, "max", None, None),
        (0.3, "min", start, None),
        (0.3, "max", start, 1),  # x = 3: y odd on the tilted lattice
    ]
    for t, objective, s, e in cases:
        _, want = brute_force(f, lattice, disorder, t, objective, s, e)
        got = jaxshear.partition_function(
            f, lattice, disorder, temperature=t, objective=objective, start_row=s, end_row=e
        )
        assert abs(got - want) <= 1e-12 * max(1.0, abs(want)), (t, objective, s, e, got, want)
        got32 = jaxshear.partition_function(
            f,
            lattice,
            disorder,
            temperature=t,
            objective=objective,
            start_row=s,
            end_row=e,
            dtype="float32",
        )
        assert abs(got32 - want) <= 1e-5 * max(1.0, abs(want)), (t, objective, got32, want)


@pytest.mark.parametrize(
    ("lattice", "disorder", "start", "end"),
    [("square", "site", None, None), ("tilted", "bond", None, None), ("square", "bond", 1, 2)],
)
def test_sampled_paths_follow_the_gibbs_probabilities(lattice, disorder, start, end):
    """Chi-square of the path counts of 20000 draws against exp(-E/T)/Z, at level ALPHA
    (paths expected fewer than 5 times pooled into one class)."""
    length, width, t, draws = 3, 4, 0.25, 20000
    f = np.nan_to_num(field_of(lattice, disorder, length, width, 7))
    energies, log_z = brute_force(f, lattice, disorder, t, start=start, end=end)
    got = jaxshear.sample_bands(
        f,
        lattice,
        disorder,
        temperature=t,
        samples=draws,
        seed=11,
        start_row=start,
        end_row=end,
    )
    assert math.isclose(got.log_z, log_z, rel_tol=1e-12)
    counts = Counter(zip(map(tuple, got.rows), map(tuple, got.step_index), strict=True))
    assert set(counts) <= set(energies)  # only paths of the lattice with these ends
    paths = list(energies)
    p = np.array([math.exp(-energies[q] / t - log_z) for q in paths])
    observed = np.array([counts.get(q, 0) for q in paths], dtype=float)
    expected = draws * p
    big = expected >= 5
    obs = np.append(observed[big], observed[~big].sum())
    exp_ = np.append(expected[big], expected[~big].sum())
    if exp_[-1] == 0:
        obs, exp_ = obs[:-1], exp_[:-1]
    chi2 = float(np.sum((obs - exp_) ** 2 / exp_))
    assert stats.chi2.sf(chi2, obs.size - 1) > ALPHA, (chi2, obs.size)
    # each draw's energy is its path's
    for rows, ks, e in zip(got.rows[:50], got.step_index[:50], got.energy[:50], strict=True):
        assert math.isclose(e, energies[(tuple(rows), tuple(ks))], rel_tol=1e-12)


@pytest.mark.parametrize(
    ("lattice", "disorder", "dtype"),
    [(lat, dis, "float64") for lat, dis in VARIANTS] + [("square", "bond", "float32")],
)
def test_small_temperature_gives_the_minimal_path(lattice, disorder, dtype):
    """Levels on a grid of 2**-10 (gaps between path energies >= 2**-10 where they differ;
    the minimum is unique for these seeds): at T = 1e-5 every draw is find_band's band."""
    length, width = 8, 6
    lat = Lattice(lattice, disorder, length, width)
    rng = np.random.default_rng(5)
    f = np.floor(rng.random(lat.public_shape) * 1024) / 1024
    band = jaxshear.find_band(f, lattice, disorder)
    got = jaxshear.sample_bands(
        f, lattice, disorder, temperature=1e-5, samples=64, seed=1, dtype=dtype
    )
    np.testing.assert_array_equal(got.rows, np.broadcast_to(band.rows, got.rows.shape))
    np.testing.assert_array_equal(got.step_index, np.broadcast_to(band.step_index, (64, 7)))
    # log Z -> -E_min / T
    assert math.isclose(
        -got.log_z * 1e-5, band.energy, rel_tol=1e-5 if dtype == "float32" else 1e-9
    )


def test_large_temperature_gives_a_uniform_directed_random_walk():
    """T = 1e8: every step index and every end row equally likely (chi-square)."""
    length, width, draws = 6, 8, 4000
    f = field_of("square", "site", length, width, 2)
    got = jaxshear.sample_bands(f, "square", "site", temperature=1e8, samples=draws, seed=3)
    steps = np.bincount(got.step_index.ravel(), minlength=3)
    assert stats.chisquare(steps).pvalue > ALPHA, steps
    ends = np.bincount(got.rows[:, -1], minlength=width)
    assert stats.chisquare(ends).pvalue > ALPHA, ends
    assert math.isclose(got.log_z, math.log(width * 3 ** (length - 1)), abs_tol=1e-6)


def test_hard_cases_stay_finite():
    # an all-equal field: a uniform measure, log Z = log(paths) - E / T exactly in float64
    f = np.full((7, 5), 0.375)
    for t in (1e-8, 1.0, 1e8):
        got = jaxshear.partition_function(f, temperature=t)
        want = math.log(5 * 3**6) - 7 * 0.375 / t
        assert math.isclose(got, want, rel_tol=1e-12), (t, got, want)
    # extreme temperatures in float32: finite, no overflow
    rng = np.random.default_rng(0)
    g = rng.random((16, 16))
    for t in (1e-8, 1e8):
        for dtype in ("float32", "float64"):
            z = jaxshear.partition_function(g, temperature=t, dtype=dtype)
            assert np.isfinite(z), (t, dtype)
            b = jaxshear.sample_bands(g, temperature=t, samples=4, dtype=dtype)
            assert np.all(np.isfinite(b.energy))
    e_min = jaxshear.find_band(g).energy
    z = jaxshear.partition_function(g, temperature=1e-8, dtype="float32")
    assert math.isclose(-z * 1e-8, e_min, rel_tol=1e-5)
    # fixed ends with unreachable sites: the draws start and end where they must
    b = jaxshear.sample_bands(
        g, "tilted", "site", temperature=0.1, samples=16, start_row=0, end_row=3
    )
    assert np.all(b.rows[:, 0] == 0)
    assert np.all(b.rows[:, -1] == 3)
    assert np.isfinite(b.log_z)
    assert np.all(np.abs(np.diff(b.rows, axis=1) % 16) != 0)  # tilted: steps -1, +1


def test_a_large_lattice_in_float32():
    """4096 x 4096 sites in float32: log Z finite, the energy of a draw on the order of
    the ground state's."""
    rng = np.random.default_rng(1)
    f = rng.random((4096, 4096), dtype=np.float32)
    z = jaxshear.partition_function(f, temperature=0.05, dtype="float32")
    assert np.isfinite(z)
    assert -0.05 * z / 4096 < 0.5  # free energy per column below the mean density


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"temperature": 0}, "temperature must be > 0 for a Gibbs measure (T = 0 is the"),
        ({"temperature": -1.0}, "temperature must be finite and >= 0"),  # the Model's rule
        ({"temperature": float("nan")}, "temperature must be finite and >= 0"),
        ({"temperature": True}, "temperature must be a real number >= 0"),
        ({"temperature": 1.0, "dtype": "float16"}, "dtype must be one of"),
        ({"temperature": 1.0, "objective": "mean"}, "objective must be one of"),
    ],
)
def test_bad_input_is_one_line(kw, message):
    with pytest.raises((ValueError, TypeError)) as err:
        jaxshear.partition_function(np.zeros((4, 4)), **kw)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


# --- the dynamics at T > 0 --------------------------------------------------------------
DYN = {
    "length": 8,
    "width": 8,
    "samples": 3,
    "steps": 120,
    "seed": 4,
    "linear_until": 120,
    "observables": ["mean_density", "hamming_distance", "band_density", "band_hash"],
}


def test_zero_temperature_is_the_min_plus_engine():
    from jaxshear import dynamics

    m0 = jaxshear.model("square", "site", 8)
    assert dynamics.finder(m0) is dynamics.SWEEP
    assert m0 == jaxshear.model("square", "site", 8, temperature=0.0)
    assert dynamics.finder(jaxshear.model("square", "site", 8, temperature=0.5)) is dynamics.GIBBS
    scene = jaxshear.Scene(steps=10, temperature=0.0)
    assert "temperature" not in scene.to_dict()  # files of T = 0 scenes read as before
    hot = jaxshear.Scene(steps=10, temperature=0.25)
    assert jaxshear.Scene.from_toml_string(hot.to_toml()).temperature == 0.25
    assert hot.model(32).temperature == 0.25


@pytest.mark.parametrize(
    ("mode", "bits", "t"),
    [("float64", 20, 1e-9), pytest.param("float32", 16, 1e-7, marks=pytest.mark.extended)],
)
def test_a_small_temperature_runs_the_zero_temperature_dynamics(mode, bits, t):
    """Where every step's minimal path is unique (checked here by enumerating every path
    of every step's field: a tie is drawn at random at T > 0, by the tie rule at T = 0),
    a small T runs the T = 0 dynamics step for step."""
    kw = dict(DYN, length=6, width=6, arithmetic=mode, bits=bits)
    steps = list(range(kw["steps"] + 1))
    cold = simulate_kw("square", "site", snapshot_steps=steps, snapshot_samples=[0, 1, 2], **kw)
    paths = np.array([rows for rows, _ in ref.all_paths("square", 6, 6)])  # (P, L)
    levels = np.rint(cold.snapshots * 2.0**bits - 0.5).astype(np.int64)  # (S, T, L, W)
    sums = levels[:, :, np.arange(6)[None, :], paths].sum(axis=-1)  # (S, T, P)
    two = np.sort(sums, axis=-1)[..., :2]
    assert np.all(two[..., 0] < two[..., 1]), "a tied minimum: choose another seed"
    warm = simulate_kw("square", "site", temperature=t, **kw)
    for name in cold.values:
        np.testing.assert_array_equal(warm.values[name], cold.values[name], err_msg=name)


@pytest.mark.parametrize(
    ("lattice", "disorder"),
    [("square", "site"), pytest.param("tilted", "bond", marks=pytest.mark.extended)],
)
def test_exact_and_float64_draw_the_same_bands_for_any_batch(lattice, disorder):
    """At T > 0 exact mode draws from the float64 densities of its levels, so it draws
    the bands of float64 mode (same bits, same words); one sample per batch too."""
    kw = dict(DYN, steps=40, linear_until=40, temperature=0.05, bits=20)
    exact = simulate_kw(lattice, disorder, **kw)
    f64 = simulate_kw(lattice, disorder, arithmetic="float64", **kw)
    one = simulate_kw(lattice, disorder, batch_size=1, **kw)
    for name in exact.values:
        np.testing.assert_array_equal(f64.values[name], exact.values[name], err_msg=name)
        np.testing.assert_array_equal(one.values[name], exact.values[name], err_msg=name)
    # the band moves: at this temperature it is not the minimal band
    cold = simulate_kw(lattice, disorder, **dict(kw, temperature=0.0))
    assert not np.array_equal(cold.values["band_hash"], exact.values["band_hash"])


def test_fixed_ends_and_max_at_a_temperature():
    res = jaxshear.simulate(
        jaxshear.model(
            "square",
            "site",
            length=10,
            width=8,
            temperature=0.1,
            start_row=3,
            end_row=5,
            objective="max",
            observables=["mean_density", "band_density"],
        ),
        samples=2,
        steps=50,
        seed=1,
        record=jaxshear.Record(final=True),
    )
    assert np.all(np.isfinite(res.values["band_density"]))
    # the final field's Gibbs draws keep the ends
    for s in range(2):
        field = res.final_levels[s].astype(np.float64)
        b = jaxshear.sample_bands(
            field, temperature=0.1, start_row=3, end_row=5, objective="max", samples=8
        )
        assert np.all(b.rows[:, 0] == 3)
        assert np.all(b.rows[:, -1] == 5)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (-0.5, "temperature must be finite and >= 0"),
        (float("inf"), "temperature must be finite and >= 0"),
        ("hot", "temperature must be a real number >= 0"),
    ],
)
def test_a_bad_temperature_is_refused_in_one_line(value, message):
    with pytest.raises(jaxshear.SceneError) as err:
        jaxshear.Scene(steps=10, temperature=value)
    assert message in str(err.value)
    with pytest.raises(ValueError, match="temperature"):
        jaxshear.model("square", "site", 8, temperature=value)


@pytest.mark.parametrize(
    ("lattice", "disorder", "objective", "t"),
    [
        ("square", "site", "min", 0.0),
        ("square", "site", "min", 0.05),
        ("tilted", "bond", "max", 0.1),
    ],
)
def test_the_energy_excess_and_free_energy_against_the_statics(lattice, disorder, objective, t):
    """band_energy_excess = (band's summed density - find_band's energy of the same field)
    per band cell (signs swapped when maximising): 0 at T = 0, > 0 somewhere at T > 0.
    free_energy = -T log Z / L of the same field by partition_function (+T log Z / L when
    maximising), find_band's energy / L at T = 0."""
    steps = 30
    res = jaxshear.simulate(
        jaxshear.model(
            lattice,
            disorder,
            length=8,
            width=8,
            temperature=t,
            objective=objective,
            observables=["band_density", "band_energy_excess", "free_energy"],
        ),
        samples=2,
        steps=steps,
        seed=2,
        record=jaxshear.Record(
            linear_until=steps, snapshot_steps=list(range(steps + 1)), snapshot_samples=[0, 1]
        ),
    )
    cells = Lattice(lattice, disorder, 8, 8).band_cells
    ground = np.array(
        [
            [
                jaxshear.find_band(
                    res.snapshots[s, i], lattice, disorder, objective=objective
                ).energy
                for i in range(steps + 1)
            ]
            for s in range(2)
        ]
    )
    excess = res.values["band_energy_excess"]
    sign = 1 if objective == "min" else -1
    np.testing.assert_allclose(
        excess, sign * (res.values["band_density"] - ground / cells), rtol=0, atol=1e-12
    )
    assert np.all(excess >= 0)
    assert (np.any(excess > 0)) == (t > 0)
    free = res.values["free_energy"]
    if t == 0:
        np.testing.assert_array_equal(free, ground / 8)
        return
    log_z = np.array(
        [
            [
                jaxshear.partition_function(
                    res.snapshots[s, i], lattice, disorder, temperature=t, objective=objective
                )
                for i in range(0, steps + 1, 5)
            ]
            for s in range(2)
        ]
    )
    np.testing.assert_allclose(free[:, ::5], -sign * t * log_z / 8, rtol=1e-12, atol=0)
    assert np.all(sign * free[:, ::5] < sign * ground[:, ::5] / 8)  # the entropy lowers F


@pytest.mark.parametrize("t", [1e-8, 1e8])
def test_the_free_energy_at_extreme_temperatures_with_fixed_ends_in_float32(t):
    """Point-to-point in float32 at T = 1e-8 and 1e8: the free energy is finite and equals
    float64's partition_function of the same field to float32's rounding (its bound with a
    fixed end includes T ln M, so its fixed-point record holds it without overflow)."""
    res = jaxshear.simulate(
        jaxshear.model(
            "square",
            "site",
            length=8,
            width=8,
            temperature=t,
            arithmetic="float32",
            start_row=0,
            end_row=3,
            observables=["free_energy"],
        ),
        samples=2,
        steps=3,
        seed=5,
        record=jaxshear.Record(linear_until=3, snapshot_steps=[0, 3], snapshot_samples=[0, 1]),
    )
    free = res.values["free_energy"]
    assert np.all(np.isfinite(free))
    for s in range(2):
        for i, step in enumerate((0, 3)):
            field = res.snapshots[s, i]
            z = jaxshear.partition_function(field, temperature=t, start_row=0, end_row=3)
            assert math.isclose(free[s, step], -t * z / 8, rel_tol=2e-6), (s, step)


@pytest.mark.extended  # the default suite resumes a hierarchical T > 0 run and batches it
def test_a_warm_run_resumes_and_splits_into_the_whole(tmp_path):
    """At T > 0 the draws depend on (seed, sample, t) only: a run stopped and resumed, or
    split by samples and merged, equals the whole run bit for bit (with the grid-point
    measurement of the final field drawing the band the next step would draw)."""
    s = jaxshear.Scene(
        name="warm",
        sizes=(8,),
        samples=3,
        steps=100,
        seed=9,
        temperature=0.05,
        observables=("mean_density", "hamming_distance", "band_energy_excess", "free_energy"),
    )
    whole = run(s, output=tmp_path / "whole.nc", execution=jaxshear.Execution(chunk=16))
    parts = [tmp_path / "p0.nc", tmp_path / "p1.nc"]
    run(s, output=parts[0], samples=(0, 1), execution=jaxshear.Execution(chunk=16))
    run(s, output=parts[1], samples=(1, 3), execution=jaxshear.Execution(chunk=16))
    assert_same_dataset(merge(parts), whole, attrs=False)
    out = tmp_path / "resumed.nc"
    ck = Checkpointing(every_chunks=2, every_minutes=None)
    partial = run(
        s, output=out, checkpoint=ck, stop=StopAfter(3), execution=jaxshear.Execution(chunk=16)
    )
    assert partial.attrs["partial"] == 1
    done = run(s, output=out, checkpoint=ck, resume=True, execution=jaxshear.Execution(chunk=16))
    assert_same_dataset(done, whole, attrs=False)
    assert jaxshear.scene_of(done).temperature == 0.05
