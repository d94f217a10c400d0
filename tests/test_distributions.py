"""Distributions, objectives and end conditions (issue: beyond the uniform minimising
model), against their laws and against brute force."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from conftest import VARIANTS

import jaxshear
from jaxshear.core.distributions import Family
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics.observables import defined_on


def words(n, seed=0):
    with jax.enable_x64(True):
        return jax.random.bits(jax.random.key(seed), (n,), jnp.uint32)


@pytest.mark.parametrize(
    ("family", "params", "mean", "var"),
    [
        ("uniform", {}, 0.5, 1 / 12),
        ("exponential", {"rate": 2.0}, 0.5, 0.25),
        ("geometric", {"q": 0.5}, 1.0, 2.0),
        ("bernoulli", {"p": 0.3}, 0.3, 0.21),
        (
            "discrete",
            {"values": [0.0, 0.25, 1.0], "probabilities": [0.5, 0.3, 0.2]},
            0.275,
            0.5 * 0.275**2 + 0.3 * 0.025**2 + 0.2 * 0.725**2,
        ),
        ("quantiles", {"values": [0.0, 0.25, 0.5, 0.75]}, 0.375, 0.078125),
    ],
)
def test_draws_follow_their_law(family, params, mean, var):
    """Sample mean and variance within 5 standard errors of the law's (grid effects are
    below 2**-12 here)."""
    fam = Family.make(family, **params)
    n = 200_000
    with jax.enable_x64(True):
        lv = np.asarray(fam.levels(words(n), 12))
    k, c = fam.grid(12)
    v = (lv + c) / 2**k
    assert abs(v.mean() - mean) < 5 * math.sqrt(var / n) + 2**-12
    assert abs(v.var() - var) < 5 * var * math.sqrt(2 / n) + 2**-11
    lo, hi = fam.support(12)
    assert v.min() >= lo - 1e-12
    assert v.max() <= hi + 1e-12


def test_exponential_levels_are_exactly_geometric():
    """floor(2**k Exp(1)) is geometric with q = exp(-2**-k): the two families draw the same
    levels from the same words (both use floor(-ln U * 2**k))."""
    k = 4
    with jax.enable_x64(True):
        w = words(50_000, 3)
        e = np.asarray(Family.make("exponential", cap=1e3).levels(w, k))
        g = np.asarray(Family.make("geometric", q=math.exp(-(2.0**-k)), cap=16_000).levels(w, k))
    assert np.mean(e == g) > 0.999  # equal but for float rounding at level boundaries


def test_table_families_are_exact_integer_maps():
    fam = Family.make("discrete", values=[0.0, 0.5], probabilities=[0.75, 0.25])
    thr, levels = fam.thresholds(8)
    assert levels.tolist() == [0, 128]  # 0.5 on the 8-bit grid
    assert thr.tolist() == [3 * 2**30]
    w = np.array([0, 3 * 2**30 - 1, 3 * 2**30, 2**32 - 1], dtype=np.uint32)
    with jax.enable_x64(True):
        got = np.asarray(fam.levels(jnp.asarray(w), 8))
    np.testing.assert_array_equal(got, [0, 0, 128, 128])


@pytest.mark.parametrize(("lattice", "disorder"), VARIANTS)
@pytest.mark.parametrize("kind", ["max", "p2l", "p2p", "p2p-max"])
def test_objectives_and_end_conditions_against_brute_force(lattice, disorder, kind):
    rng = np.random.default_rng(len(kind))
    length, width = 5, 6
    lat = jaxshear.core.lattice.Lattice(lattice, disorder, length, width)
    objective = "max" if kind.endswith("max") else "min"
    start = 2 if kind != "max" else None
    end = (2 + (length - 1)) % width if kind.startswith("p2p") else None
    if lattice == "tilted" and end is not None:
        end = (2 + 2) % width  # parity: x + y even at x = L - 1 = 4
    for levels in (3, 10**6):
        field = rng.integers(0, levels, size=lat.public_shape).astype(np.float64)
        rows, ks, e = ref.brute_force_band(field, lattice, disorder, objective, start, end)
        band = jaxshear.find_band(
            field, lattice, disorder, objective=objective, start_row=start, end_row=end
        )
        np.testing.assert_array_equal(band.rows, rows)
        np.testing.assert_array_equal(band.step_index, ks)
        assert band.energy == e
        np.testing.assert_array_equal(
            band.unwrapped - band.unwrapped[0], np.concatenate([[0], np.cumsum(band.steps)])
        )


@pytest.mark.extended  # 13 s; fixed ends and max: find_band's tests and tests/test_thermal.py
def test_dynamics_with_fixed_ends_and_maximisation_are_exact_and_monotone():
    shape = {"length": 12, "width": 8, "start_row": 2, "waiting_times": (0, 30)}
    shape["observables"] = defined_on(Lattice("square", "site", 12, 8))
    kw = {"samples": 3, "steps": 300, "seed": 2}
    kw["record"] = jaxshear.Record(final=True, linear_until=300)
    for objective in ("min", "max"):
        model = jaxshear.model("square", "site", objective=objective, **shape)
        res = jaxshear.simulate(model, **kw)
        rho = res.values["mean_density"]
        diffs = np.diff(rho, axis=1)
        assert np.all(diffs >= 0) if objective == "min" else np.all(diffs <= 0)
        np.testing.assert_array_equal(res.final_total, res.final_levels.reshape(3, -1).sum(1))
        f64 = jaxshear.simulate(
            jaxshear.model(
                "square", "site", objective=objective, arithmetic="float64", bits=20, **shape
            ),
            **kw,
        )
        for name in res.values:
            np.testing.assert_array_equal(f64.values[name], res.values[name], err_msg=name)
        band0 = jaxshear.find_band(
            res.final_levels[0].astype(np.float64),
            "square",
            "site",
            objective=objective,
            start_row=2,
        )
        assert band0.rows[0] == 2


def test_band_displacement_is_the_unwrapped_end_to_end_displacement():
    g = jaxshear.ground_states("square", "site", length=20, width=6, samples=8, seed=4)
    res = jaxshear.simulate(
        jaxshear.model("square", "site", length=20, width=6, observables=["band_displacement"]),
        samples=8,
        seed=4,
        record=jaxshear.Record(snapshot_steps=[0]),
    )
    for s in range(8):
        band = jaxshear.find_band(res.snapshots[s, 0], "square", "site")
        assert g.displacement[s] == band.unwrapped[-1] - band.unwrapped[0]
        assert res.values["band_displacement"][s, 0] == g.displacement[s]
        assert g.energy[s] == pytest.approx(band.energy, rel=1e-12)
    assert np.abs(g.displacement).max() > 0


def test_scenes_with_distributions_round_trip_and_refuse_bad_parameters():
    s = jaxshear.Scene.from_toml_string(
        'sizes = [8]\nsteps = 20\nobjective = "max"\nstart_row = 1\n'
        '[initial]\nfamily = "exponential"\nrate = 2.0\n'
        '[refresh]\nfamily = "exponential"\ncap = 10.0\n'
    )
    assert jaxshear.Scene.from_toml_string(s.to_toml()) == s
    assert s.initial.p["rate"] == 2.0
    ds = jaxshear.run(s, write=False)
    assert "mean_density_deficit" in ds
    for text, match in [
        (
            'steps = 1\n[refresh]\nfamily = "exponential"\nrte = 2.0\n',
            r"refresh has no parameter 'rte' for family 'exponential'",
        ),
        ('steps = 1\n[refresh]\nfamily = "geometric"\n', r"refresh needs the parameter"),
        ('steps = 1\n[refresh]\nfamily = "bernoulli"\np = 1.5\n', r"refresh.p must lie in"),
        (
            'steps = 1\n[refresh]\nfamily = "geometric"\nq = 0.5\n',
            r"must share one fixed-point grid",
        ),
        ('steps = 1\nobjective = "median"\n', r"objective must be one of"),
        ("steps = 1\nend_row = 2\n", r"end_row needs start_row"),
        ("steps = 1\nsizes = [8]\nstart_row = 9\n", r"start_row must be a row in \[0, 8\)"),
        (
            'steps = 1\nlattice = "tilted"\nsizes = [8]\nstart_row = 1\n',
            r"start_row must have x \+ y even",
        ),
        (
            'steps = 1\narithmetic = "float32"\n[initial]\nfamily = "exponential"\n'
            '[refresh]\nfamily = "exponential"\n',
            r"are not exact in float32",
        ),
        (
            'steps = 1\n[refresh]\nfamily = "quantiles"\nvalues = [0.1, 0.2, 0.3]\n',
            r"must hold a power of two",
        ),
    ]:
        with pytest.raises(jaxshear.SceneError, match=match):
            jaxshear.Scene.from_toml_string(text)


def test_user_fields_outside_the_declared_range_are_refused():
    field = np.full((6, 5), 30.0)
    with pytest.raises(ValueError, match=r"in the support \[0.000488281, 25.0005\] of the initial"):
        jaxshear.simulate(
            jaxshear.model(
                "square",
                "site",
                length=6,
                width=5,
                bits=10,
                initial="exponential",
                refresh="exponential",
            ),
            initial_field=field,
        )


def test_many_sample_statics_keep_one_batch_of_fields_at_a_time():
    """ground_states and simulate (without return_final) free each finished batch's
    state, so memory does not grow with the number of samples; results are unchanged."""
    from jaxshear.ensemble.simulation import Ensemble

    model = jaxshear.model("square", "site", length=12, width=8)
    kw = {"samples": 12, "seed": 3, "steps": 5, "execution": jaxshear.Execution(batch_size=4)}
    kept = Ensemble(model, **kw)
    freed = Ensemble(model, keep_states=False, **kw)
    kept.run()
    freed.run()
    assert all(r.state is not None for r in kept.runs.values())
    assert len(freed.runs) == 3
    assert all(r.state is None for r in freed.runs.values())
    a, b = kept.result(), freed.result()
    for name in a.values:
        np.testing.assert_array_equal(a.values[name], b.values[name])
    with pytest.raises(ValueError, match="return_final needs the final states"):
        freed.result(return_final=True)
    kw = {"samples": 12, "seed": 3, "execution": jaxshear.Execution(batch_size=4)}
    g = jaxshear.ground_states(model, **kw)
    band = jaxshear.simulate(model, steps=0, **kw)
    np.testing.assert_allclose(g.energy / 12, band.values["band_density"][:, 0], rtol=1e-12)


def test_plots_show_the_observables_derived_from_the_law_and_objective(tmp_path):
    """1 - <rho> and 0.5 - rho_SB for the paper's uniform minimisation; the distance from
    the law's limit and mean otherwise (positive, so it shows on a log axis)."""
    from jaxshear.files.plots import panel, plot_observables

    base = jaxshear.Scene(name="p", sizes=[8], samples=3, steps=30)
    ds = jaxshear.run(base, write=False)
    var, transform, label, _ = panel(ds, "mean_density")
    assert (var, label) == ("mean_density_deficit", r"$1 - \langle\rho\rangle$")
    np.testing.assert_allclose(transform(ds[var].values, 8), 1 - ds["mean_density"].values)
    exp_max = base.replace(
        initial={"family": "exponential", "cap": 8.0},
        refresh={"family": "exponential", "cap": 8.0},
        objective="max",
    )
    ds = jaxshear.run(exp_max, write=False)
    var, _, label, _ = panel(ds, "mean_density")
    assert (var, label) == ("mean_density_deficit", r"$\langle\rho\rangle - 0$")
    assert np.all(ds[var].values > 0)  # <rho> off a maximising band stays above inf = 0
    var, _, label, _ = panel(ds, "band_density")
    assert var == "band_density_excess"
    assert label.startswith(r"$\rho_{SB} - 1")
    assert plot_observables(ds, tmp_path / "p.png").stat().st_size > 10_000
