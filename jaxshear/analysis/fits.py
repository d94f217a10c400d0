"""Fits that say when they fail: every fit returns chi^2, its degrees of freedom and its
p-value; a form with p < :data:`P_REJECT` or chi^2/dof > :data:`CHI2_DOF_REJECT` is
rejected and its parameters carry no error;
an accepted one carries the Birge-scaled error (the plain error times sqrt(chi^2/dof) when
that exceeds 1). Errors may be given per point (independent points) or as a covariance
matrix (points of one run's curve share samples: :func:`mean_covariance` or
:func:`bootstrap_covariance`).

Forms: a straight line or any linear model (:func:`fit_linear`), a power law
(:func:`fit_power_law`, in logarithms), a constant (:func:`constancy_test`, the test that
an exponent does not drift), and the corrections-to-scaling forms y = a - b N^-x
(:func:`fit_saturating`) and y = a N^z (1 + c N^-w) (:func:`fit_power_corrected`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

P_REJECT = 0.003  # a form whose chi^2 has a p-value below this is rejected (3 sigma)
CHI2_DOF_REJECT = 2.0  # ... and so is one with chi^2/dof above this (few degrees of freedom)


def p_value(chi2: float, dof: int) -> float:
    """P(chi^2_dof >= chi2): the probability of a chi^2 at least this large if the form
    and the errors are right; nan without degrees of freedom."""
    if dof <= 0 or not np.isfinite(chi2):
        return float("nan")
    return float(stats.chi2.sf(chi2, dof))


def p_text(p: float) -> str:
    """'p = 0.018', 'p < 1e-300' (below the range of floats), 'p = n/a'."""
    if not np.isfinite(p):
        return "p = n/a"
    return f"p = {p:.2g}" if p >= 1e-300 else "p < 1e-300"


@dataclass(frozen=True)
class Fit:
    """A least-squares fit: the form's name, its parameters (``names``, ``params``),
    their plain errors (from the covariance of the estimates, before any scaling),
    chi^2, degrees of freedom, p-value, and which errors were used ("full covariance"
    or "independent points")."""

    form: str
    names: tuple
    params: np.ndarray
    plain_errors: np.ndarray
    chi2: float
    dof: int
    p_value: float
    errors_used: str = "independent points"
    extra: dict = field(default_factory=dict)

    @property
    def chi2_dof(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    @property
    def rejected(self) -> bool:
        """True when p < :data:`P_REJECT` or chi^2/dof > :data:`CHI2_DOF_REJECT`: the form
        does not describe the data (with few degrees of freedom the second is the
        stricter: chi^2/dof = 2.4 at 7 dof has p = 0.018)."""
        if self.dof <= 0 or not np.isfinite(self.p_value):
            return False
        return bool(self.p_value < P_REJECT or self.chi2_dof > CHI2_DOF_REJECT)

    @property
    def birge(self) -> float:
        """sqrt(chi^2/dof) when above 1, else 1 (nan without degrees of freedom)."""
        if self.dof <= 0:
            return float("nan")
        return float(np.sqrt(max(self.chi2_dof, 1.0)))

    def value(self, name: str) -> float:
        return float(self.params[self.names.index(name)])

    def error(self, name: str) -> float:
        """The Birge-scaled error of a parameter; nan for a rejected form or a fit with
        no degrees of freedom (an exact fit has no error from its residuals)."""
        if self.rejected or self.dof <= 0:
            return float("nan")
        return float(self.plain_errors[self.names.index(name)] * self.birge)

    def quality(self) -> str:
        """'chi2/dof = 1.3 (p = 0.27)', or with 'form rejected: ' in front."""
        if self.dof <= 0:
            return "no degrees of freedom"
        text = f"chi2/dof = {self.chi2_dof:.3g} ({p_text(self.p_value)})"
        return ("form rejected: " + text) if self.rejected else text

    def brief(self, digits: int = 3) -> str:
        """'chi2/dof = 1.3, p = 0.27', for use inside a parenthesis ('no degrees of
        freedom' without any)."""
        if self.dof <= 0:
            return "no degrees of freedom"
        return f"chi2/dof = {self.chi2_dof:.{digits}g}, {p_text(self.p_value)}"

    def describe(self, name: str, digits: int = 3) -> str:
        """The parameter with its error and the fit's quality, or the rejection alone:
        'z = 0.19 +- 0.02, chi2/dof = 1.3 (p = 0.27)'."""
        if self.rejected:
            return f"{name}: {self.quality()} (no error quoted)"
        v, e = self.value(name), self.error(name)
        err = f" +- {e:.2g}" if np.isfinite(e) else ""
        return f"{name} = {v:.{digits}g}{err}, {self.quality()}"


def _whitener(sigma, n: int):
    """(function that whitens a residual vector, which errors were used) from per-point
    errors (n,) or a covariance matrix (n, n). A singular or non-finite covariance falls
    back to its diagonal."""
    s = np.asarray(sigma, dtype=float)
    if s.ndim == 1:
        if s.shape != (n,) or np.any(~np.isfinite(s)) or np.any(s <= 0):
            raise ValueError("sigma: per-point errors must be finite and positive, one a point")
        return (lambda r: np.asarray(r) / s), "independent points"
    if s.shape != (n, n):
        raise ValueError(f"sigma: covariance of shape {s.shape} for {n} points")
    try:
        chol = np.linalg.cholesky(s)
        if not np.all(np.isfinite(chol)):
            raise np.linalg.LinAlgError
    except np.linalg.LinAlgError:
        d = np.sqrt(np.diag(s))
        return (lambda r: np.asarray(r) / d), "independent points (covariance singular)"
    return (lambda r: np.linalg.solve(chol, np.asarray(r))), "full covariance"


def fit_linear(design, y, sigma, names, form: str = "linear") -> Fit:
    """Generalised least squares of y = design @ p with per-point errors or a covariance
    ``sigma``."""
    design, y = np.asarray(design, dtype=float), np.asarray(y, dtype=float)
    white, used = _whitener(sigma, y.size)
    a = np.column_stack([white(design[:, j]) for j in range(design.shape[1])])
    b = white(y)
    p, *_ = np.linalg.lstsq(a, b, rcond=None)
    cov = np.linalg.pinv(a.T @ a)
    chi2 = float(np.sum((b - a @ p) ** 2))
    dof = int(y.size - design.shape[1])
    return Fit(form, tuple(names), p, np.sqrt(np.diag(cov)), chi2, dof, p_value(chi2, dof), used)


def fit_x_errors(column, x, dx, y, dy, names, form: str = "linear", iterations: int = 3) -> Fit:
    """y = a + b column(x) by weighted least squares with the error of x carried into
    the error of y (effective variance: dy^2 + (b column'(x) dx)^2, b from the previous
    iteration, ``iterations`` times; points independent). ``names``: (a's, b's)."""
    x, dx = np.asarray(x, dtype=float), np.asarray(dx, dtype=float)
    y, dy = np.asarray(y, dtype=float), np.asarray(dy, dtype=float)
    design = np.column_stack([np.ones_like(x), column(x)])
    fit = fit_linear(design, y, dy, names, form=form)
    h = 1e-6
    slope = (column(x + h) - column(x - h)) / (2 * h)
    for _ in range(iterations):
        sigma = np.sqrt(dy**2 + (fit.params[1] * slope * dx) ** 2)
        fit = fit_linear(design, y, sigma, names, form=form)
    return fit


def fit_power_law(x, y, sigma) -> Fit:
    """y = a x^z, fitted as ln y = ln a + z ln x with the errors of ln y taken as
    sigma / y (a covariance as sigma / (y y^T)). Parameters "ln_a" and "z"."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if np.any(x <= 0) or np.any(y <= 0):
        raise ValueError("fit_power_law: x and y must be positive")
    s = np.asarray(sigma, dtype=float)
    s = s / y if s.ndim == 1 else s / np.outer(y, y)
    design = np.column_stack([np.ones_like(x), np.log(x)])
    return fit_linear(design, np.log(y), s, ("ln_a", "z"), form="y = a x^z")


def test_value(values, value: float, sigma) -> Fit:
    """The chi^2 test that ``values`` (errors or covariance ``sigma``) equal a fixed
    ``value`` (no parameter fitted: dof = the number of values); rejected means they do
    not, e.g. an exponent against its predicted value."""
    v = np.asarray(values, dtype=float)
    white, used = _whitener(sigma, v.size)
    chi2 = float(np.sum(white(v - value) ** 2))
    empty = np.zeros(0)
    return Fit(f"= {value:.6g}", (), empty, empty, chi2, v.size, p_value(chi2, v.size), used)


def constancy_test(values, sigma) -> Fit:
    """The weighted mean of values and the chi^2 test that they are one constant (e.g.
    an effective exponent that should not drift): rejected means they drift. Parameter
    "c". ``sigma``: errors of independent values, or their covariance."""
    v = np.asarray(values, dtype=float)
    return fit_linear(np.ones((v.size, 1)), v, sigma, ("c",), form="constant")


def _fit_nonlinear(model, x, y, sigma, starts, names, form) -> Fit:
    """Least squares of a nonlinear model(x, *p) from several starting points (the best
    end wins); errors from the Jacobian at the optimum."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    white, used = _whitener(sigma, y.size)
    best = None
    for p0 in starts:
        with np.errstate(all="ignore"):
            try:
                res = optimize.least_squares(
                    lambda p: white(model(x, *p) - y), np.asarray(p0, dtype=float), method="lm"
                )
            except (ValueError, np.linalg.LinAlgError):
                continue
        if np.all(np.isfinite(res.fun)) and (best is None or res.cost < best.cost):
            best = res
    if best is None:
        nan = np.full(len(names), np.nan)
        return Fit(form, tuple(names), nan, nan, float("nan"), y.size - len(names), np.nan, used)
    jac = best.jac
    cov = np.linalg.pinv(jac.T @ jac)
    chi2 = float(np.sum(best.fun**2))
    dof = int(y.size - len(names))
    return Fit(
        form,
        tuple(names),
        best.x,
        np.sqrt(np.abs(np.diag(cov))),
        chi2,
        dof,
        p_value(chi2, dof),
        used,
    )


def fit_saturating(n, y, sigma, exponents=None) -> Fit:
    """y = a - b N^-x (a quantity that tends to a with a correction to scaling): the
    starting points come from a grid of x (``exponents``, default 0.05 .. 3) with a and b
    from linear least squares at each, then all three are refined together. Parameters
    "a", "b", "x"."""
    n, y = np.asarray(n, dtype=float), np.asarray(y, dtype=float)
    grid = np.geomspace(0.05, 3.0, 60) if exponents is None else np.asarray(exponents)
    white, _ = _whitener(sigma, y.size)
    scored = []
    for x in grid:
        design = np.column_stack([np.ones_like(n), -(n**-x)])
        a = np.column_stack([white(design[:, j]) for j in range(2)])
        p, *_ = np.linalg.lstsq(a, white(y), rcond=None)
        scored.append((float(np.sum((white(y) - a @ p) ** 2)), (p[0], p[1], x)))
    scored.sort(key=lambda s: s[0])
    starts = [s[1] for s in scored[:3]]
    return _fit_nonlinear(
        lambda n, a, b, x: a - b * n**-x, n, y, sigma, starts, ("a", "b", "x"), "y = a - b N^-x"
    )


def fit_power_corrected(n, y, sigma, exponents=None) -> Fit:
    """y = a N^z (1 + c N^-w) (a power law with a correction to scaling): starting points
    from a grid of w (``exponents``, default 0.1 .. 3) with (ln a, z, c) from the
    linearised form at each, then all four refined together. Parameters "a", "z", "c",
    "w". With five sizes it has one degree of freedom."""
    n, y = np.asarray(n, dtype=float), np.asarray(y, dtype=float)
    grid = np.geomspace(0.1, 3.0, 30) if exponents is None else np.asarray(exponents)
    base = fit_power_law(n, y, sigma)
    a0, z0 = float(np.exp(base.params[0])), float(base.params[1])
    starts = [(a0, z0, c, w) for w in grid[::5] for c in (-1.0, 1.0)]
    return _fit_nonlinear(
        lambda n, a, z, c, w: a * n**z * (1 + c * n**-w),
        n,
        y,
        sigma,
        starts,
        ("a", "z", "c", "w"),
        "y = a N^z (1 + c N^-w)",
    )


def mean_covariance(per_sample) -> np.ndarray:
    """Covariance matrix of the ensemble means at the points of one run (samples x
    points): the samples' covariance over the number of samples, from the samples finite
    at every point."""
    x = np.asarray(per_sample, dtype=float)
    x = x[np.all(np.isfinite(x), axis=1)]
    return np.atleast_2d(np.cov(x, rowvar=False, ddof=1)) / x.shape[0]


def resampled_means(per_sample, n_boot: int = 200, seed: int = 0) -> np.ndarray:
    """The ensemble means of ``n_boot`` resamples of the samples (rows of per_sample,
    samples x points; fixed seed; NaN entries skipped): (n_boot, points)."""
    from jaxshear.analysis.series import mean_sem

    ps = np.asarray(per_sample, dtype=float)
    rng = np.random.default_rng(seed)
    k = ps.shape[0]
    return np.array([mean_sem(ps[rng.integers(0, k, k)])[0] for _ in range(n_boot)])


def calibrated_p(chi2, chi2_of, fitted, means, replicates):
    """The p-value of a fit to the points of one curve, calibrated by the bootstrap rather
    than by the chi^2 law (its points share samples, so its chi^2 with per-point errors is
    not chi^2-distributed): the fraction of curves made of the fitted form plus resampled
    fluctuations of the mean (``fitted + replicates - means``) whose chi^2, refitted by
    ``chi2_of`` (curves (rows, points) -> chi^2 (rows,)), is at least the data's ``chi2``.
    Returns (p = (1 + exceed) / (1 + curves), exceed, curves); with no curve reaching the
    data's chi^2, p is an upper bound."""
    null = np.asarray(
        chi2_of(np.asarray(fitted)[None, :] + (np.asarray(replicates) - np.asarray(means)[None, :]))
    )
    exceed = int(np.sum(null >= chi2))
    return (1 + exceed) / (1 + null.size), exceed, int(null.size)


def bootstrap_covariance(per_sample, statistic, n_boot: int = 500, seed: int = 0):
    """Covariance of a vector ``statistic`` of the per-sample array (samples first),
    from ``n_boot`` resamples of the samples with replacement (fixed seed). Replicates
    with a non-finite entry are dropped. Returns (the statistic on the data, covariance,
    number of replicates used)."""
    per_sample = np.asarray(per_sample)
    rng = np.random.default_rng(seed)
    n = per_sample.shape[0]
    reps = np.array(
        [
            np.asarray(statistic(per_sample[rng.integers(0, n, n)]), dtype=float)
            for _ in range(n_boot)
        ]
    )
    reps = reps[np.all(np.isfinite(reps), axis=1)]
    value = np.asarray(statistic(per_sample), dtype=float)
    return value, np.atleast_2d(np.cov(reps, rowvar=False, ddof=1)), int(reps.shape[0])


def fit_power_laws(t, y, dy, exponents=None, n_terms: int = 2):
    """Weighted least-squares fit of y(t) = sum_i a_i t**(-e_i), i = 1..n_terms (1 or 2),
    with amplitudes a_i >= 0: every exponent combination on the grid ``exponents``
    (default 0.002 .. 2, log-spaced, 200 values) gets its best amplitudes by linear least
    squares, and the combination of least chi^2 wins. Returns (exponents, amplitudes,
    chi2 per degree of freedom), exponents ascending."""
    t, y, dy = (np.asarray(a, dtype=float) for a in (t, y, dy))
    keep = np.isfinite(t) & np.isfinite(y) & np.isfinite(dy) & (dy > 0) & (t > 0)
    t, y, dy = t[keep], y[keep], dy[keep]
    grid = np.geomspace(0.002, 2.0, 200) if exponents is None else np.asarray(exponents)
    best = (np.inf, None, None)
    logt = np.log(t)
    cols = np.exp(-grid[:, None] * logt[None, :]) / dy[None, :]  # (grid, points)
    target = y / dy
    if n_terms == 1:
        for i, e in enumerate(grid):
            c = cols[i]
            a = max(float(c @ target / (c @ c)), 0.0)
            chi2 = float(np.sum((target - a * c) ** 2))
            if chi2 < best[0]:
                best = (chi2, (e,), (a,))
    else:
        # every pair (i < j) at once: column j orthogonalised against column i (one
        # Gram-Schmidt step), the amplitudes from the two projections, chi^2 from the
        # residual; pairs with a negative amplitude are out. argmin takes the first of
        # equal minima in (i, j) order, as a loop over the pairs would.
        i, j = np.triu_indices(grid.size, 1)
        ci, cj = cols[i], cols[j]
        nii = np.einsum("kp,kp->k", ci, ci)
        pij = np.einsum("kp,kp->k", ci, cj) / nii
        r = cj - pij[:, None] * ci
        aj = (r @ target) / np.einsum("kp,kp->k", r, r)
        ai = (ci @ target) / nii - pij * aj
        res = target[None, :] - ai[:, None] * ci - aj[:, None] * cj
        chi2 = np.where((ai < 0) | (aj < 0), np.inf, np.einsum("kp,kp->k", res, res))
        k = int(np.argmin(chi2)) if chi2.size else 0
        if chi2.size and np.isfinite(chi2[k]):
            best = (float(chi2[k]), (grid[i[k]], grid[j[k]]), (float(ai[k]), float(aj[k])))
    dof = max(t.size - 2 * n_terms, 1)
    return np.array(best[1]), np.array(best[2]), best[0] / dof


def fit_log_linear(g, y, dy) -> tuple[float, float, float, int]:
    """Weighted least-squares fit of ln y = a + b g (g: any transform of the abscissa, e.g.
    rho, rho^2, 1/(1 - rho), ln(1 - rho)), with the error of ln y taken as dy / y.
    Points with non-finite values, y <= 0 or dy <= 0 are dropped. Returns (a, b,
    chi^2 per degree of freedom, degrees of freedom = points - 2); with fewer than 3
    points the chi^2 per degree of freedom is nan."""
    g, y, dy = (np.asarray(v, dtype=float) for v in (g, y, dy))
    keep = np.isfinite(g) & np.isfinite(y) & np.isfinite(dy) & (y > 0) & (dy > 0)
    g, ly, s = g[keep], np.log(y[keep]), dy[keep] / y[keep]
    if g.size < 2:
        return float("nan"), float("nan"), float("nan"), 0
    m = np.stack([np.ones_like(g), g], axis=1) / s[:, None]
    (a, b), *_ = np.linalg.lstsq(m, ly / s, rcond=None)
    chi2 = float(np.sum((ly - a - b * g) ** 2 / s**2))
    dof = g.size - 2
    return float(a), float(b), (chi2 / dof if dof > 0 else float("nan")), dof
