"""The first band is a directed polymer's ground state: exact results of KPZ theory.

Johansson (Comm. Math. Phys. 209, 437, 2000): last-passage percolation with Exp(1)
weights on the up/right lattice -- the tilted lattice here, 2n - 1 columns, both ends in
row 0, maximisation, W > 2n so that no path wraps -- has G(n, n)/n -> 4 and
chi = (G - 4n) / (2**(4/3) n**(1/3)) -> Tracy-Widom GUE (mean -1.7710868, variance
0.8131948, Bornemann, Math. Comp. 79, 871, 2010); with geometric weights of parameter q,
G/n -> 2 sqrt(q) / (1 - sqrt(q)); point to line, chi -> 2**(-2/3) TW-GOE (mean -0.7601,
variance 0.6380). Tolerances: 4 standard errors of an extrapolation in the stated
finite-size form a + b n**(-omega) over n = 16, 32, 64, with omega = 2/3, except for the
point-to-line mean, which converges as n**(-1/3) (both measured up to n = 256, see
docs/kpz.md), not a hand-tuned number.
"""

import numpy as np
import pytest

import jaxshear
from jaxshear.analysis import fit_linear, lpp_energies, moments

SIZES = (16, 32, 64)
SAMPLES = 3000


def extrapolate(ns, values, errors, omega=2 / 3):
    """Weighted least squares a + b n**(-omega): returns (a, its standard error)."""
    x = np.asarray(ns, dtype=float) ** (-omega)
    fit = fit_linear(np.column_stack([np.ones_like(x), x]), values, np.asarray(errors), "ab")
    return fit.params[0], fit.plain_errors[0]


@pytest.mark.parametrize(
    ("end", "mean_inf", "var_inf", "omega"),
    [
        (0, -1.7710868, 0.8131948, 2 / 3),  # point to point: TW-GUE
        # point to line: 2**(-2/3) TW-GOE (the extended pass: the same code path as point
        # to point, its end left free)
        pytest.param(None, -0.7601, 0.6380, 1 / 3, marks=pytest.mark.extended),
    ],
)
def test_exponential_lpp_converges_to_tracy_widom(end, mean_inf, var_inf, omega):
    means, mean_err, variances, var_err = [], [], [], []
    for i, n in enumerate(SIZES):
        e = lpp_energies(n, SAMPLES, seed=10 + i, initial={"family": "exponential"}, end_row=end)
        chi = (e - 4 * n) / (2 ** (4 / 3) * n ** (1 / 3))
        m, dm, v, dv = moments(chi)
        means.append(m)
        mean_err.append(dm)
        variances.append(v)
        var_err.append(dv)
    a, da = extrapolate(SIZES, means, mean_err, omega)
    assert abs(a - mean_inf) < 4 * da, (means, a, da)
    b, db = extrapolate(SIZES, variances, var_err)
    assert abs(b - var_inf) < 4 * db, (variances, b, db)
    toward = np.sign(mean_inf - means[0])  # GUE from above, GOE from below (measured)
    assert np.all(np.diff(means) * toward > 0)


def test_geometric_lpp_has_johansson_s_limit_exactly_in_integers():
    q = 0.5
    limit = 2 * np.sqrt(q) / (1 - np.sqrt(q))
    per_n, err = [], []
    for i, n in enumerate(SIZES):
        e = lpp_energies(n, 1000, seed=20 + i, initial={"family": "geometric", "q": q, "cap": 200})
        assert np.all(e == np.round(e))  # integer weights, integer sums
        per_n.append(e.mean() / n)
        err.append(e.std(ddof=1) / np.sqrt(e.size) / n)
    a, da = extrapolate(SIZES, per_n, err)
    assert abs(a - limit) < 4 * da, (per_n, a, da, limit)


def test_statics_scene_is_the_ground_states_of_independent_fields(tmp_path):
    """A scene of zero steps (experiments/kpz/statics.toml, shrunk) gives, per sample, the
    ground-state energy per site and displacement that ground_states gives."""
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "experiments" / "kpz" / "statics.toml"
    scene = jaxshear.Scene.from_toml(path)
    small = scene.replace(sizes=[8, 16], samples=20, steps=0)
    assert scene.steps in (0, (0,) * len(scene.sizes))
    ds = jaxshear.run(small, write=False)
    for n in (8, 16):
        g = jaxshear.ground_states("square", "site", n, samples=20, seed=scene.seed)
        per_site = ds["band_density_per_sample"].sel(size=n).isel(point=0).values
        np.testing.assert_allclose(per_site * n, g.energy, rtol=1e-12)
        disp = ds["band_displacement_per_sample"].sel(size=n).isel(point=0).values
        np.testing.assert_array_equal(disp, g.displacement)
