"""Effective exponents: the local exponent d ln y / d ln t in sliding windows of t, with
bootstrap errors over samples and the test that it is one constant, and any estimator
(e.g. the aging exponent mu) in sliding windows of its keys (e.g. waiting times), so that a
drifting exponent is shown as a drift and never fitted as a constant."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jaxshear.analysis.fits import Fit, constancy_test


@dataclass(frozen=True)
class LocalExponents:
    """The local exponent in each window: ``centres`` (geometric mean of the window's t),
    ``values``, ``errors`` (bootstrap over samples), ``windows`` ((first t, last t) of
    each), and ``drift``: the chi^2 test that all windows share one exponent, with the
    bootstrap covariance between the (overlapping) windows; ``drift.rejected`` means the
    exponent drifts."""

    centres: np.ndarray
    values: np.ndarray
    errors: np.ndarray
    windows: list
    drift: Fit | None


def _window_slopes(lt, means, width: int, step: int):
    out = []
    for i in range(0, lt.size - width + 1, step):
        u, v = lt[i : i + width], means[i : i + width]
        if np.any(~np.isfinite(v)) or np.any(v <= 0):
            out.append(np.nan)
            continue
        out.append(float(np.polyfit(u, np.log(v), 1)[0]))
    return np.asarray(out)


def local_exponents(
    t, per_sample, width: int = 5, step: int | None = None, n_boot: int = 300, seed: int = 0
) -> LocalExponents:
    """d ln y / d ln t of the ensemble mean in windows of ``width`` consecutive grid
    points (t > 0), moved by ``step`` points (default: width - 1, windows sharing one
    end point): a least-squares line through ln(mean) against ln t in each window.
    Errors and the covariance between windows from ``n_boot`` resamples of the samples
    (rows of ``per_sample``, samples x points; fixed ``seed``)."""
    t = np.asarray(t, dtype=float)
    ps = np.atleast_2d(np.asarray(per_sample, dtype=float))
    keep = np.isfinite(t) & (t > 0)
    t, ps = t[keep], ps[:, keep]
    order = np.argsort(t)
    t, ps = t[order], ps[:, order]
    step = max(width - 1, 1) if step is None else step
    lt = np.log(t)
    from jaxshear.analysis.series import _mean_recorded

    values = _window_slopes(lt, _mean_recorded(ps), width, step)
    starts = list(range(0, lt.size - width + 1, step))
    centres = np.array([np.exp(lt[i : i + width].mean()) for i in starts])
    windows = [(float(t[i]), float(t[i + width - 1])) for i in starts]
    rng = np.random.default_rng(seed)
    n = ps.shape[0]
    reps = np.array(
        [
            _window_slopes(lt, _mean_recorded(ps[rng.integers(0, n, n)]), width, step)
            for _ in range(n_boot)
        ]
    )
    errors = (
        np.array([np.nanstd(reps[:, j], ddof=1) for j in range(values.size)])
        if values.size
        else values
    )
    drift = None
    ok = np.isfinite(values) & np.all(np.isfinite(reps), axis=0)
    if ok.sum() >= 2:
        good = reps[:, ok][np.all(np.isfinite(reps[:, ok]), axis=1)]
        drift = constancy_test(values[ok], np.cov(good, rowvar=False, ddof=1))
    return LocalExponents(centres, values, errors, windows, drift)


def sliding(keys, estimate, width: int, step: int = 1):
    """``estimate(subset)`` -> (value, error) on each window of ``width`` consecutive
    ``keys`` (e.g. waiting times), moved by ``step``: [(subset, value, error), ...]."""
    keys = list(keys)
    return [
        (tuple(keys[i : i + width]), *estimate(keys[i : i + width]))
        for i in range(0, len(keys) - width + 1, step)
    ]


def drift_test(values, errors) -> Fit:
    """The chi^2 test that independent estimates (e.g. an exponent from disjoint
    windows) are one constant: :func:`jaxshear.analysis.fits.constancy_test` on the finite
    ones. Rejected: the estimate drifts."""
    v, e = np.asarray(values, dtype=float), np.asarray(errors, dtype=float)
    ok = np.isfinite(v) & np.isfinite(e) & (e > 0)
    return constancy_test(v[ok], e[ok])
