"""Analysis of ensemble results, NumPy only (no xarray except where a helper reads two
result files), so that it works on arrays from :func:`jaxshear.simulate` or from a result
file alike. docs/api.md lists it; docs/statistics.md says what each verdict rests on.

- :mod:`~jaxshear.analysis.series`: values between grid points, crossing times, the
  bootstrap over samples, mean and standard error, local slopes.
- :mod:`~jaxshear.analysis.collapse`: the Houdayer-Hartmann collapse quality S and the
  calibrated verdict against its split-half null.
- :mod:`~jaxshear.analysis.fits`: fits with chi^2, dof and p-value, rejection at
  p < 0.003, Birge-scaled errors, covariances between points, corrections to scaling.
- :mod:`~jaxshear.analysis.exponents`: effective exponents in sliding windows, drift tests.
- :mod:`~jaxshear.analysis.crossings`: crossings with three interpolations (systematic =
  half their range) and bootstrap errors; threshold scans.
- :mod:`~jaxshear.analysis.nulls`: the shuffled-field null, the homogeneous refresh null,
  the band profile, cluster sizes against random placements, the check that two results
  are paired.
- :mod:`~jaxshear.analysis.report`: numbers with errors, verdict words, findings blocks.
- :mod:`~jaxshear.analysis.lpp`: the last-passage-percolation embedding and moments.

Every bootstrap resamples samples, never points, with a fixed seed.
"""

from jaxshear.analysis.collapse import (
    COLLAPSES,
    DOES_NOT_COLLAPSE,
    CollapseTest,
    SizeDifferences,
    best_collapse_exponent,
    collapse_quality,
    collapse_test,
    curve_nulls,
    log_curve,
    pooled_null,
    size_differences,
    split_half_null,
    verdict_against,
)
from jaxshear.analysis.crossings import (
    METHODS,
    Crossing,
    SizeDependence,
    crossing_with_systematics,
    interpolated_crossing,
    size_dependence,
    threshold_scan,
)
from jaxshear.analysis.exponents import LocalExponents, drift_test, local_exponents, sliding
from jaxshear.analysis.fits import (
    CHI2_DOF_REJECT,
    P_REJECT,
    Fit,
    bootstrap_covariance,
    calibrated_p,
    constancy_test,
    fit_linear,
    fit_log_linear,
    fit_power_corrected,
    fit_power_law,
    fit_power_laws,
    fit_saturating,
    fit_x_errors,
    mean_covariance,
    p_text,
    p_value,
    resampled_means,
    test_value,
)
from jaxshear.analysis.lpp import lpp_energies, moments
from jaxshear.analysis.nulls import (
    NotPaired,
    ShuffledNull,
    band_profile,
    cluster_sizes,
    homogeneous_age_distribution,
    homogeneous_refresh_fraction,
    near_far,
    pairing,
    random_placement_null,
    require_paired,
    shuffled_field_null,
)
from jaxshear.analysis.report import (
    CANNOT_DECIDE,
    NOT_SUPPORTED,
    SUPPORTED,
    VERDICTS,
    Finding,
    findings_block,
    fmt,
    z_score,
)
from jaxshear.analysis.series import (
    bootstrap,
    crossing_time,
    crossing_time_bootstrap,
    local_slope,
    mean_sem,
    rise_time,
    samples_at,
    value_at,
)

__all__ = [
    "CANNOT_DECIDE",
    "CHI2_DOF_REJECT",
    "COLLAPSES",
    "DOES_NOT_COLLAPSE",
    "METHODS",
    "NOT_SUPPORTED",
    "P_REJECT",
    "SUPPORTED",
    "VERDICTS",
    "CollapseTest",
    "Crossing",
    "Finding",
    "Fit",
    "LocalExponents",
    "NotPaired",
    "ShuffledNull",
    "SizeDependence",
    "SizeDifferences",
    "band_profile",
    "best_collapse_exponent",
    "bootstrap",
    "bootstrap_covariance",
    "calibrated_p",
    "cluster_sizes",
    "collapse_quality",
    "collapse_test",
    "constancy_test",
    "crossing_time",
    "crossing_time_bootstrap",
    "crossing_with_systematics",
    "curve_nulls",
    "drift_test",
    "findings_block",
    "fit_linear",
    "fit_log_linear",
    "fit_power_corrected",
    "fit_power_law",
    "fit_power_laws",
    "fit_saturating",
    "fit_x_errors",
    "fmt",
    "homogeneous_age_distribution",
    "homogeneous_refresh_fraction",
    "interpolated_crossing",
    "local_exponents",
    "local_slope",
    "log_curve",
    "lpp_energies",
    "mean_covariance",
    "mean_sem",
    "moments",
    "near_far",
    "p_text",
    "p_value",
    "pairing",
    "pooled_null",
    "random_placement_null",
    "require_paired",
    "resampled_means",
    "rise_time",
    "samples_at",
    "shuffled_field_null",
    "size_dependence",
    "size_differences",
    "sliding",
    "split_half_null",
    "test_value",
    "threshold_scan",
    "value_at",
    "verdict_against",
    "z_score",
]
