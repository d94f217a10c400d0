"""The verdict tools of jaxshear.analysis on inputs with known answers: a collapse that
holds (accepted at about the stated rate) and one that fails, a drifting exponent and a
constant one, a fit whose form is wrong, p-values that are uniform under the right form,
interpolations whose crossings (and so their systematic) are known exactly, the pairing
check, and the shuffled-field null."""

import numpy as np
import pytest

import jaxshear
from jaxshear import analysis as A


def _curves(rng, offsets, samples=32):
    """Curves of one master function on shifted grids, with noise correlated along each
    curve (a random walk per sample, as points of one run are), plus an offset each."""
    out = []
    for k, off in enumerate(offsets):
        x = np.linspace(0.0, 1.0, 24) + 0.013 * k
        walk = np.cumsum(rng.normal(0, 0.02, (samples, x.size)), axis=1) / np.sqrt(x.size)
        out.append((x, 1.5 + np.sin(3 * x)[None, :] + off + walk))
    return out


def _mean_curve(x, ps):
    m, e = A.mean_sem(ps)
    return x, m, e


def test_a_collapse_that_holds_is_accepted_at_about_the_stated_rate():
    rng = np.random.default_rng(5)
    verdicts = [
        A.collapse_test(_curves(rng, (0, 0, 0)), _mean_curve, splits=100, seed=i).verdict
        for i in range(30)
    ]
    accepted = verdicts.count(A.COLLAPSES) / len(verdicts)
    rejected = verdicts.count(A.DOES_NOT_COLLAPSE) / len(verdicts)
    assert accepted >= 0.8, verdicts
    assert rejected <= 0.1, verdicts


def test_a_collapse_that_fails_is_rejected_and_the_null_is_seeded():
    rng = np.random.default_rng(6)
    curves = _curves(rng, (0.0, 0.01, 0.02))  # a few standard errors apart
    a = A.collapse_test(curves, _mean_curve, splits=100, seed=3)
    assert a.verdict == A.DOES_NOT_COLLAPSE, a.describe()
    b = A.collapse_test(curves, _mean_curve, splits=100, seed=3)
    np.testing.assert_array_equal(a.null, b.null)
    assert "split-half null" in a.describe()
    # between the null's 95 % and 99.7 % points the verdict is "cannot be decided"
    null = np.linspace(0.5, 3.0, 1001)
    assert A.verdict_against(1.0, null) == A.COLLAPSES
    assert A.verdict_against(np.quantile(null, 0.99), null) == A.CANNOT_DECIDE
    assert A.verdict_against(3.5, null) == A.DOES_NOT_COLLAPSE
    assert A.verdict_against(1.0, []) == A.CANNOT_DECIDE


def test_a_drifting_exponent_is_shown_as_a_drift_and_a_constant_one_is_not():
    rng = np.random.default_rng(7)
    t = np.geomspace(1, 1e4, 33)
    noise = np.exp(rng.normal(0, 0.03, (48, t.size)))
    drifting = A.local_exponents(t, t ** -(0.5 + 0.1 * np.log10(t)) * noise, width=5)
    # d ln y / d ln t of t^-(a + b log10 t) is -(a + 2 b log10 t)
    exact = -(0.5 + 0.2 * np.log10(drifting.centres))
    assert np.all(np.abs(drifting.values - exact) < 4 * drifting.errors + 0.01)
    assert drifting.drift.rejected, drifting.drift.quality()
    constant = A.local_exponents(t, t**-0.5 * noise, width=5)
    assert not constant.drift.rejected, constant.drift.quality()
    assert abs(constant.drift.value("c") + 0.5) < 4 * constant.drift.error("c")
    # independent estimates: the drift test on values that are one constant and on a ramp
    assert not A.drift_test([1.0, 1.1, 0.95, 1.02], [0.05] * 4).rejected
    assert A.drift_test([1.0, 1.3, 1.6, 1.9], [0.05] * 4).rejected
    windows = A.sliding([1, 10, 100, 1000], lambda k: (float(np.mean(k)), 1.0), 2)
    assert [w[0] for w in windows] == [(1, 10), (10, 100), (100, 1000)]


def test_a_fit_whose_form_is_wrong_is_rejected_and_carries_no_error():
    rng = np.random.default_rng(8)
    n = np.array([32.0, 64, 128, 256, 512])
    sigma = np.full(n.size, 1e-3)
    y = 1 - 0.8 * n**-0.65 + rng.normal(0, 1e-3, n.size)
    power = A.fit_power_law(n, y, sigma)
    assert power.rejected
    assert np.isnan(power.error("z"))
    assert "rejected" in power.describe("z")
    saturating = A.fit_saturating(n, y, sigma)
    assert not saturating.rejected, saturating.quality()
    assert abs(saturating.value("x") - 0.65) < 3 * saturating.error("x")
    assert abs(saturating.value("a") - 1.0) < 3 * saturating.error("a")
    corrected = A.fit_power_corrected(n, y, sigma)
    assert corrected.dof == 1
    assert np.isfinite(corrected.chi2)


def test_p_values_are_uniform_under_the_right_form_and_birge_scales_the_error():
    rng = np.random.default_rng(9)
    x = np.linspace(0, 1, 12)
    design = np.column_stack([np.ones_like(x), x])
    ps = [
        A.fit_linear(
            design, 2 + 3 * x + rng.normal(0, 0.1, x.size), np.full(x.size, 0.1), "ab"
        ).p_value
        for _ in range(400)
    ]
    assert 0.02 <= np.mean(np.array(ps) < 0.05) <= 0.09
    assert 0.4 <= np.mean(ps) <= 0.6
    # residuals that leave chi2/dof = 1.5 exactly: the error scaled by its root
    v = (-1.0) ** np.arange(x.size)
    v -= design @ np.linalg.lstsq(design, v, rcond=None)[0]  # orthogonal to the line
    y = 2 + 3 * x + v * 0.1 * np.sqrt(1.5 * (x.size - 2) / (v @ v))
    fit = A.fit_linear(design, y, np.full(x.size, 0.1), "ab")
    assert fit.chi2_dof == pytest.approx(1.5)
    assert not fit.rejected
    assert fit.error("b") == pytest.approx(fit.plain_errors[1] * np.sqrt(fit.chi2_dof))
    # chi2/dof = 2.6 at 2 dof: p = 0.07, rejected by the chi2/dof rule
    bumped = 2 + 3 * x[:4] + np.array([0.0, 0.17, -0.17, 0.0])
    far = A.fit_linear(design[:4], bumped, np.full(4, 0.1), "ab")
    assert far.chi2_dof > 2
    assert far.p_value > A.P_REJECT
    assert far.rejected
    assert np.isnan(far.error("b"))
    # a covariance matrix with the same diagonal gives the same fit as per-point errors
    diag = A.fit_linear(design, y, np.diag(np.full(x.size, 0.01)), "ab")
    assert diag.chi2 == pytest.approx(fit.chi2)
    assert diag.errors_used == "full covariance"
    assert A.p_value(3.0, 0) != A.p_value(3.0, 0)  # nan without degrees of freedom


def test_points_that_share_samples_get_their_covariance():
    rng = np.random.default_rng(10)
    common = rng.normal(0, 1, (400, 1))
    ps = common + rng.normal(0, 0.1, (400, 5))  # strongly correlated points
    cov = A.mean_covariance(ps)
    assert cov.shape == (5, 5)
    assert cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1]) > 0.9
    value, bcov, used = A.bootstrap_covariance(ps, lambda s: s.mean(axis=0), n_boot=300, seed=1)
    assert used == 300
    np.testing.assert_allclose(bcov, cov, rtol=0.3)
    np.testing.assert_allclose(value, ps.mean(axis=0))


def test_interpolations_whose_crossings_are_known():
    x = np.array([1.0, 2, 3, 4])
    y = x**2  # the not-a-knot spline through 4 points of a cubic is the cubic itself
    lin = A.interpolated_crossing(x, y, 5.0, "linear", log_x=False)
    spl = A.interpolated_crossing(x, y, 5.0, "spline", log_x=False)
    pch = A.interpolated_crossing(x, y, 5.0, "pchip", log_x=False)
    assert lin == pytest.approx(2.2, abs=1e-12)
    assert spl == pytest.approx(np.sqrt(5.0), abs=1e-10)
    assert abs(pch - np.sqrt(5.0)) < 0.01
    assert pch != spl
    # falling curves, and a level never reached
    assert A.interpolated_crossing(x, -y, -5.0, "spline", log_x=False) == pytest.approx(np.sqrt(5))
    assert np.isnan(A.interpolated_crossing(x, y, 50.0))
    # a power law is a straight line in log-log: the three agree and the systematic is 0
    t = np.geomspace(1, 100, 9)
    ps = np.tile(t**-0.5, (20, 1)) * np.linspace(0.9, 1.1, 20)[:, None]
    c = A.crossing_with_systematics(t, ps, 0.2, log_x=True, log_y=True, n_boot=50)
    assert c.value == pytest.approx(25.0, rel=1e-9)
    assert c.syst == pytest.approx(0, abs=1e-9)
    assert c.stat > 0
    assert "(syst)" in c.text()
    # on y = x^2 the systematic is half the range of the three
    per = [np.full(4, v) + np.array([-0.01, 0.01, -0.01, 0.01]) for v in y]
    c = A.crossing_with_systematics(x, per, 5.0, log_x=False, n_boot=50)
    three = [lin, pch, spl]
    assert c.syst == pytest.approx((max(three) - min(three)) / 2, rel=1e-6)
    assert c.methods == pytest.approx(dict(zip(A.METHODS, [lin, pch, spl], strict=True)))
    scan = A.threshold_scan(t, ps, [0.5, 0.2, 0.1], log_y=True, n_boot=20)
    assert [s.value for s in scan] == pytest.approx([4.0, 25.0, 100.0], rel=1e-9)


def test_pairing_is_checked_from_the_files_before_pairing():
    xr = pytest.importorskip("xarray")

    def result(seed, first=0, initial=(0.5, 0.51)):
        ds = xr.Dataset(
            {
                "mean_density_per_sample": (
                    ("size", "sample", "point"),
                    [[[v, v] for v in initial]],
                ),
                "first_sample": ("size", [first]),
                "n_samples": ("size", [len(initial)]),
            },
            coords={"size": [64]},
            attrs={"seed": seed},
        )
        return ds

    assert A.pairing(result(1), result(1)) == ""
    A.require_paired(result(1), result(1))
    with pytest.raises(A.NotPaired, match="seed: 1 against 2"):
        A.require_paired(result(1), result(2))
    with pytest.raises(A.NotPaired, match="first_sample at N = 64: 0 against 4"):
        A.require_paired(result(1), result(1, first=4))
    with pytest.raises(A.NotPaired, match="initial fields"):
        A.require_paired(result(1), result(1, initial=(0.5, 0.52)))


def test_the_shuffled_field_null_sees_structure_only_where_there_is_some():
    rng = np.random.default_rng(11)
    plain = rng.random((4, 16, 48))
    null = A.shuffled_field_null(plain, shuffles=2, seed=1, near=(1, 2), far=12)
    assert abs(null.z) < 4, null  # no structure: the data's excess is the null's
    assert null.null > 0  # a minimal path alone leaves denser cells beside it
    built = plain.copy()
    built[:, :, 20] = 0.01  # a low row, with a dense canyon on both sides
    built[:, :, 19] = built[:, :, 21] = 0.99
    canyon = A.shuffled_field_null(built, shuffles=2, seed=1, near=(1, 2), far=12)
    assert canyon.z > 4, canyon
    assert canyon.ratio > 2, canyon
    with pytest.raises(ValueError, match="disorder"):
        A.shuffled_field_null(plain, disorder="bond")


def test_findings_and_numbers_with_errors():
    f = A.Finding("t_c1 / N tends to 1", "x = 0.65 +- 0.06", A.SUPPORTED, "fit p = 0.2")
    assert f.sentence() == "t_c1 / N tends to 1: x = 0.65 +- 0.06. **Supported** (fit p = 0.2)."
    block = A.findings_block([f] * 10)
    assert block.startswith("## Findings\n\n1. ")
    assert block.count("\n") == 12
    with pytest.raises(ValueError, match="1 to 10"):
        A.findings_block([f] * 11)
    with pytest.raises(ValueError, match="verdict"):
        A.Finding("a", "b", "confirmed")
    assert A.fmt(0.3684, 0.0031, syst=0.02) == "0.368 +- 0.0031 +- 0.02"
    assert A.fmt(float("nan"), 1.0) == "n/a"
    assert A.fmt(2.0) == "2"
    m, e = A.mean_sem(np.array([1.0, 2.0, 3.0, np.nan]))
    assert (m, e) == (2.0, pytest.approx(1 / np.sqrt(3)))


def test_corrections_to_a_collapse_are_measured_between_successive_sizes():
    rng = np.random.default_rng(12)
    sizes = [32, 64, 128, 256, 512]
    taus = [0.5, 1.0, 2.0]
    curves = []
    for n in sizes:
        t = np.geomspace(0.1, 10, 25) * n
        y = np.exp(-t / n) * (1 + 2.0 / n)  # one function of t/N with an O(1/N) correction
        curves.append((t, y[None, :] * np.exp(rng.normal(0, 0.002, (64, t.size)))))
    sd = A.size_differences(sizes, curves, taus, [[tau * n for tau in taus] for n in sizes])
    assert sd.pairs == ((32, 64), (64, 128), (128, 256), (256, 512))
    exact = np.log((1 + 2.0 / np.array(sizes[1:])) / (1 + 2.0 / np.array(sizes[:-1])))
    assert np.all(np.abs(sd.diff - exact[:, None]) < 5 * sd.err)
    assert not sd.joint.rejected, sd.joint.quality()
    assert abs(sd.joint.value("z") + 1) < 3 * sd.joint.error("z") + 0.02
    # the per-sample values at times between grid points are value_at's before averaging
    t, ps = curves[0]
    at = [5.0, 33.3, float(t[3])]
    per = A.samples_at(t, ps, at)
    for j, a in enumerate(at):
        assert per[:, j].mean() == pytest.approx(A.value_at(t, ps, a)[0], rel=1e-12)
    assert np.all(np.isnan(A.samples_at(t, ps, [1e9])))


def test_a_crossing_s_size_dependence_and_a_fixed_value():
    rng = np.random.default_rng(13)
    sizes = np.array([64.0, 128, 256])
    temps = np.array([0.1, 0.3, 1.0, 3.0])

    def crossings(shift):
        out = []
        for n in sizes:
            level = 1 / (1 + (shift(n) / temps) ** 2)  # crosses 0.5 at T = shift(N)
            per = [rng.normal(v, 0.01, 32) for v in level]
            out.append(A.crossing_with_systematics(temps, per, 0.5, n_boot=100))
        return out

    flat = A.size_dependence(sizes, crossings(lambda n: 0.5))
    assert not flat.differ, flat.constancy.quality()
    assert abs(flat.power.value("z")) < 3 * flat.power.plain_errors[1] + 3 * flat.z_syst
    grows = A.size_dependence(sizes, crossings(lambda n: 0.5 * (n / 64) ** 0.3))
    assert grows.differ
    assert grows.spread > 0
    assert "z =" in grows.z_text() or "rejected" in grows.z_text()
    fixed = A.test_value([1.0, 1.1, 0.9], 1.0, [0.1, 0.1, 0.1])
    assert fixed.chi2 == pytest.approx(2.0)
    assert fixed.dof == 3
    assert not fixed.rejected
    assert A.test_value([1.0, 1.1, 0.9], 2.0, [0.1] * 3).rejected
    assert A.p_text(0.0) == "p < 1e-300"
    assert fixed.brief(2) == f"chi2/dof = 0.67, p = {fixed.p_value:.2g}"


def test_per_curve_nulls_pool_like_the_null_of_the_set():
    rng = np.random.default_rng(14)
    curves = _curves(rng, (0, 0))
    nulls = A.curve_nulls(curves, _mean_curve, splits=50, seed=7)
    one = A.split_half_null(curves[:1], _mean_curve, splits=50, seed=7)
    np.testing.assert_array_equal(nulls[0][0], one)
    assert nulls[0][1] == curves[0][0].size
    pooled = A.pooled_null(nulls)
    np.testing.assert_allclose(pooled, (nulls[0][0] + nulls[1][0]) / 2)


def test_errors_of_x_are_carried_into_the_fit():
    rng = np.random.default_rng(15)
    x_true = np.linspace(0, 1, 30)
    dx = np.full(x_true.size, 0.05)
    x = x_true + rng.normal(0, 0.05, x_true.size)
    y = 2 + 3 * x_true + rng.normal(0, 0.01, x_true.size)
    dy = np.full(x_true.size, 0.01)
    plain = A.fit_linear(np.column_stack([np.ones_like(x), x]), y, dy, ("a", "b"))
    assert plain.rejected  # the x errors, left out, make the line look wrong
    fit = A.fit_x_errors(lambda v: v, x, dx, y, dy, ("a", "b"))
    assert not fit.rejected, fit.quality()
    assert abs(fit.value("b") - 3) < 3 * fit.error("b")


def test_a_fit_along_one_curve_gets_a_calibrated_p_value():
    """Points of one curve share samples: chi2 with per-point errors is not chi2-distributed
    (with errors that accumulate along the curve the plain p of the right form is near 1,
    too lenient to reject anything close), the bootstrap-calibrated p-value is fair."""
    rng = np.random.default_rng(16)
    x = np.linspace(0, 1, 20)
    design = np.column_stack([np.ones_like(x), x])

    def chi2_of(curves, dy):
        coef, *_ = np.linalg.lstsq(design / dy[:, None], (curves / dy).T, rcond=None)
        return np.sum(((curves - (design @ coef).T) / dy) ** 2, axis=1), (design @ coef).T

    def p_of(truth):
        walk = np.cumsum(rng.normal(0, 0.05, (32, x.size)), axis=1)  # correlated points
        ps = truth[None, :] + walk
        m, dy = A.mean_sem(ps)
        chi2, fitted = chi2_of(m[None, :], dy)
        reps = A.resampled_means(ps, 100, seed=1)
        plain.append(A.p_value(chi2[0], x.size - 2))
        return A.calibrated_p(chi2[0], lambda c: chi2_of(c, dy)[0], fitted[0], m, reps)[0]

    plain = []

    right = [p_of(1 + 2 * x) for _ in range(40)]
    assert np.mean(np.array(right) < 0.05) <= 0.2, right
    assert np.mean(right) >= 0.02
    assert np.median(plain) > 0.9
    wrong = [p_of(1 + 2 * x + 1.5 * np.sin(6 * x)) for _ in range(10)]
    assert np.mean(np.array(wrong) < 0.05) >= 0.8, wrong


def test_pairing_compares_the_whole_initial_field_where_the_bands_differ():
    """Two temperatures of one seed: their first bands differ, so <rho> off the band at
    t = 0 differs, but the whole field's mean (rebuilt from <rho> and rho_SB at t = 0 of
    the 64 cells, 8 on the band) is the same; the padding beyond n_samples is left out."""
    xr = pytest.importorskip("xarray")
    scene = jaxshear.Scene(
        name="p", lattice="square", disorder="site", sizes=(8,), samples=(2,), steps=4
    )

    def result(off, band):
        return xr.Dataset(
            {
                "mean_density_per_sample": (("size", "sample", "point"), [[[v, v] for v in off]]),
                "band_density_per_sample": (("size", "sample", "point"), [[[v, v] for v in band]]),
                "first_sample": ("size", [0]),
                "n_samples": ("size", [2]),
            },
            coords={"size": [8]},
            attrs={"seed": 1, "scene": scene.to_toml()},
        )

    cold = result((0.5, 0.5, np.nan), (0.25, 0.5, np.nan))  # the third sample: padding
    hot = result((27 / 56, 0.5, 0.7), (0.375, 0.5, 0.1))  # the same 64-cell sums
    assert A.pairing(cold, hot) == ""
    moved = result((27 / 56 + 1e-6, 0.5, np.nan), (0.375, 0.5, np.nan))
    assert "mean initial density differs" in A.pairing(cold, moved)
