"""The analysis helpers on data with known answers."""

import numpy as np
import pytest

from jaxshear.analysis import bootstrap, collapse_quality, crossing_time


def synthetic(sizes, exponent, noise, seed=0):
    """Curves y(t) = f(t / N**exponent) + noise, f a smooth decay, on log axes."""
    rng = np.random.default_rng(seed)
    curves = []
    for n in sizes:
        t = np.geomspace(1, 1000 * n, 60)
        x = np.log(t / n)
        y = np.log(1 / (1 + (t / n**exponent) ** 0.7))
        dy = np.full_like(y, noise)
        curves.append((x, y + rng.normal(0, noise, y.size), dy))
    return curves


def test_collapse_quality_is_about_one_for_a_true_collapse_and_large_otherwise():
    sizes = [32, 64, 128, 256]
    good, n = collapse_quality(synthetic(sizes, 1.0, 0.02))
    assert n > 100
    # S is a mean of ~n terms of order one: within a few of its standard deviations of 1
    assert abs(good - 1) < 4 * np.sqrt(2 / n) + 0.15
    bad, _ = collapse_quality(synthetic(sizes, 1.3, 0.02))
    assert bad > 10  # measured 35 for this mismatch


def test_collapse_quality_skips_points_no_other_curve_covers():
    x = np.linspace(0, 1, 5)
    s, n = collapse_quality([(x, x, np.full(5, 0.1)), (x + 10, x, np.full(5, 0.1))])
    assert n == 0
    assert np.isnan(s)


def test_crossing_time_interpolates_in_log_space():
    t = np.array([1.0, 10.0, 100.0, 1000.0])
    y = 1.0 / t  # y = 0.03 at t = 33.3...
    assert crossing_time(t, y, 0.03) == pytest.approx(1 / 0.03, rel=1e-12)
    assert np.isnan(crossing_time(t, y, 1e-9))
    assert crossing_time(t, 1 - t / 2000, 0.5, log=False) == pytest.approx(1000.0)


def test_bootstrap_standard_error_of_a_mean():
    data = np.random.default_rng(1).normal(5.0, 2.0, size=400)
    value, err, reps = bootstrap(data, np.mean, n_boot=2000, seed=3)
    assert value == data.mean()
    assert reps.shape == (2000,)
    assert err == pytest.approx(data.std(ddof=1) / np.sqrt(400), rel=0.1)


def test_band_profile_on_a_known_canyon():
    from jaxshear.analysis import band_profile

    width = 8  # 6 columns
    rows = np.array([1, 2, 3, 3, 2, 1])
    y = np.arange(width)
    dist = (y[None, :] - rows[:, None] + width // 2) % width - width // 2  # signed
    field = np.abs(dist) / 4.0  # density = |distance| / 4: a canyon around the band
    offsets, profile = band_profile(field, rows)
    np.testing.assert_array_equal(offsets, np.arange(-4, 4))
    np.testing.assert_allclose(profile, np.abs(offsets) / 4.0)
    field[:, ::2] = np.nan  # cells off a lattice are left out
    _, p2 = band_profile(field, rows)
    assert np.all(np.isfinite(p2))


def _flood_fill_sizes(mask):
    """Brute force: a stack flood fill, open in x, periodic in y."""
    length, width = mask.shape
    seen = np.zeros(mask.shape, bool)
    sizes = []
    for x0, y0 in zip(*np.nonzero(mask), strict=True):
        if seen[x0, y0]:
            continue
        seen[x0, y0], stack, count = True, [(x0, y0)], 0
        while stack:
            x, y = stack.pop()
            count += 1
            for nx, ny in ((x - 1, y), (x + 1, y), (x, (y - 1) % width), (x, (y + 1) % width)):
                if 0 <= nx < length and mask[nx, ny] and not seen[nx, ny]:
                    seen[nx, ny] = True
                    stack.append((nx, ny))
        sizes.append(count)
    return sorted(sizes)


def test_cluster_sizes_match_a_flood_fill_and_wrap_in_y_only():
    from jaxshear.analysis import cluster_sizes, random_placement_null

    rng = np.random.default_rng(3)
    for fill in (0.0, 0.2, 0.55, 0.8, 1.0):  # below, near and above percolation
        for shape in ((1, 7), (7, 1), (13, 9), (40, 32)):
            mask = rng.random(shape) < fill
            assert sorted(cluster_sizes(mask)) == _flood_fill_sizes(mask), (fill, shape)
    ring = np.zeros((4, 6), bool)
    ring[1] = True  # one row of x across the periodic y: a single cluster
    assert list(cluster_sizes(ring)) == [6]
    ends = np.zeros((4, 6), bool)
    ends[0, 2] = ends[3, 2] = True  # first and last x are not neighbours
    assert list(cluster_sizes(ends)) == [1, 1]
    with pytest.raises(ValueError, match="mask: shape"):
        cluster_sizes(np.zeros(5, bool))
    null = random_placement_null(ring, placements=20, seed=1)
    assert null.shape == (20, 2)
    assert np.all((null[:, 0] >= 1) & (null[:, 0] <= 6))
    np.testing.assert_array_equal(null, random_placement_null(ring, placements=20, seed=1))


def test_crossing_time_bootstrap_error_shrinks_with_samples():
    from jaxshear.analysis import crossing_time_bootstrap

    rng = np.random.default_rng(0)
    t = np.geomspace(1, 1000, 40)
    errs = []
    for n in (16, 256):
        per = 1 / (1 + t / 30)[None, :] * (1 + rng.normal(0, 0.05, (n, 1)))
        value, err = crossing_time_bootstrap(t, per, 0.5, n_boot=300)
        assert value == pytest.approx(30, rel=0.1)
        errs.append(err)
    assert errs[1] < errs[0] / 2


def test_fit_power_laws_recovers_known_exponents():
    from jaxshear.analysis import fit_power_laws, local_slope

    t = np.geomspace(10, 1e5, 50)
    y = 0.5 * t**-0.05 + 3.0 * t**-0.6
    dy = 1e-4 * y
    e, a, chi2 = fit_power_laws(t, y, dy, exponents=np.geomspace(0.01, 1.0, 120))
    _, _, chi2_one = fit_power_laws(t, y, dy, n_terms=1)
    assert chi2 < chi2_one / 100  # two power laws describe it, one does not
    np.testing.assert_allclose(e, [0.05, 0.6], rtol=0.05)
    np.testing.assert_allclose(a, [0.5, 3.0], rtol=0.15)
    e1, _, _ = fit_power_laws(t, 2 * t**-0.3, 1e-3 * t**-0.3, n_terms=1)
    assert e1[0] == pytest.approx(0.3, rel=0.03)
    mid, slope = local_slope(t, 2 * t**-0.3)
    np.testing.assert_allclose(slope, -0.3, rtol=1e-10)
    assert mid.size == t.size - 1


def test_helpers_take_a_padded_series_of_a_result_as_it_is(tiny_result):
    """ds.sel(size=N) of a size with fewer grid points ends in padding (t = -1, NaN):
    the helpers skip it and give what they give on the size's own points."""
    from jaxshear.analysis import crossing_time_bootstrap, fit_power_laws, local_slope
    from jaxshear.files.io import series

    one, own = tiny_result.sel(size=8), series(tiny_result, 8)
    assert one["t"].values[-1] == -1
    assert own.sizes["point"] == one.sizes["point"] - 1
    for ds in (one, own):
        assert np.isnan(ds["t_over_N"].values[-1]) == (ds is one)
    per = 1 - one["mean_density_per_sample"].dropna("sample", how="all").values
    per_own = 1 - own["mean_density_per_sample"].dropna("sample", how="all").values
    level = float(np.nanmean(per[:, 3:5]))  # 1 - <rho> falls through it between t = 3, 4
    for log in (True, False):
        got = crossing_time_bootstrap(one["t"].values, per, level, n_boot=20, log=log)
        want = crossing_time_bootstrap(own["t"].values, per_own, level, n_boot=20, log=log)
        assert got == want
        assert np.isfinite(got[0])
        x = one["t"].values
        y = 1 - one["mean_density"].values
        assert crossing_time(x, y, y[2], log=log) == crossing_time(x[:-1], y[:-1], y[2], log=log)
    y = 1 - one["mean_density"].values
    np.testing.assert_array_equal(local_slope(one["t"], y)[1], local_slope(own["t"], y[:-1])[1])
    e = np.geomspace(0.05, 1, 20)
    fit = fit_power_laws(one["t"], y, np.full(y.shape, 0.01), exponents=e, n_terms=1)
    fit_own = fit_power_laws(own["t"], y[:-1], np.full(y.size - 1, 0.01), exponents=e, n_terms=1)
    assert fit[0] == fit_own[0]


def test_value_at_interpolates_each_sample_on_the_log_grid():
    from jaxshear.analysis import value_at

    t = np.array([0.0, 1.0, 10.0, 100.0, -1.0])  # t = 0 and the padding skipped in log
    y = np.array([[9.0, 1.0, 2.0, 3.0, np.nan], [9.0, 3.0, 4.0, 5.0, np.nan]])
    assert value_at(t, y, 10.0) == (3.0, 1.0)  # a grid point: its values exactly
    m, e = value_at(t, y, 10**0.25)  # a quarter of the way from 1 to 10 in log t
    assert np.isclose(m, 2.25)
    assert np.isclose(e, 1.0)
    m, _ = value_at(t, y, 5.5, log=False)  # halfway from 1 to 10 in t
    assert np.isclose(m, 2.5)
    assert np.isnan(value_at(t, y, 1000.0)[0])
    assert np.isnan(value_at(t, y, 0.5)[0])
    m, e = value_at(t, np.array([[1.0, 1.0, 2.0, 3.0, 0.0], [np.nan] * 5]), 100.0)
    assert m == 3.0
    assert np.isnan(e)


def test_rise_time_interpolates_linearly_in_y_and_log_t():
    from jaxshear.analysis import rise_time

    t = np.array([0, 1, 10, 100])
    y = np.array([0.0, 0.2, 0.6, 1.0])
    # level 0.4: halfway from 0.2 to 0.6, i.e. at sqrt(1 * 10) in log t
    assert rise_time(t, y, 0.4) == pytest.approx(np.sqrt(10))
    assert rise_time(t, y, 0.4, log=False) == pytest.approx(5.5)
    assert rise_time(t, y, 1.0) == pytest.approx(100)  # the largest value: first point there
    assert np.isnan(rise_time(t, y, 1.1))
    assert np.isnan(rise_time(t[1:], y[1:], 0.1))  # already above at the first point


def test_homogeneous_null_model_matches_a_direct_simulation():
    from jaxshear.analysis import homogeneous_age_distribution, homogeneous_refresh_fraction

    f, t = 0.05, 40
    dist = homogeneous_age_distribution(t, f)
    assert dist.sum() == pytest.approx(1.0)
    # direct enumeration: P(age = a) = f (1-f)^(a-1), a = 1..t; P(age = t + 1) = (1-f)^t
    ages = np.arange(1, t + 2)
    p = np.where(ages <= t, f * (1 - f) ** (ages - 1), (1 - f) ** t)
    bins = np.floor(np.log2(ages)).astype(int)
    assert np.allclose(dist[:7], np.bincount(bins, weights=p, minlength=7))
    assert homogeneous_age_distribution(0, f)[0] == pytest.approx(1.0)  # age 1 at t = 0
    # refreshed at least k times: binomial tail, against a small Monte Carlo
    rng = np.random.default_rng(3)
    counts = rng.binomial(t, f, size=200_000)
    for k in (1, 2, 4):
        assert homogeneous_refresh_fraction([t], f, k)[0] == pytest.approx(
            np.mean(counts >= k), abs=0.005
        )
    assert homogeneous_refresh_fraction([t], f, 1)[0] == pytest.approx(1 - (1 - f) ** t)
    assert homogeneous_refresh_fraction([0, 1], f, 2).tolist() == [0.0, 0.0]


def test_fit_log_linear_recovers_the_parameters_and_a_unit_chi2():
    from jaxshear.analysis import fit_log_linear

    rng = np.random.default_rng(1)
    rho = np.linspace(0.7, 0.95, 40)
    y = 3.0 * np.exp(-12.0 * rho)
    dy = 0.02 * y
    a, b, chi2, dof = fit_log_linear(rho, y * (1 + rng.normal(0, 0.02, rho.size)), dy)
    assert dof == 38
    assert a == pytest.approx(np.log(3.0), abs=0.1)
    assert b == pytest.approx(-12.0, abs=0.15)
    assert 0.5 < chi2 < 1.6
    # a wrong form (a power law in 1 - rho) fits the exact exponential badly
    assert fit_log_linear(np.log(1 - rho), y, dy)[2] > 10


def test_best_collapse_exponent_finds_the_scaling_exponent():
    from jaxshear.analysis import best_collapse_exponent

    rng = np.random.default_rng(2)
    tws = [10.0, 100.0, 1000.0]
    data = []
    for tw in tws:
        tau = np.geomspace(1, 10 * tw, 40)
        q = 1 / (1 + (tau / tw**0.7) ** 1.2)
        data.append((tw, tau, q + rng.normal(0, 0.005, tau.size)))

    def curves_of(mu):
        return [(np.log(tau / tw**mu), q, np.full(q.size, 0.005)) for tw, tau, q in data]

    mu, s = best_collapse_exponent(curves_of, np.linspace(0, 1.5, 16))
    assert mu == pytest.approx(0.7, abs=0.02)
    assert s < 2
