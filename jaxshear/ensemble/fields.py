"""The statics of one given field: its minimal band (:func:`find_band`), its partition
function at a temperature T > 0 (:func:`partition_function`) and paths drawn from its
Gibbs measure (:func:`sample_bands`). Each validates the field, builds the
:class:`~jaxshear.dynamics.Model` of the field's layout (its lattice, objective, ends and
temperature, checked there) and calls the solver of the lattice's geometry
(:mod:`jaxshear.bands.solvers`), the one the time step calls. Densities are taken as
given, not quantized.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear.bands import solvers, thermal
from jaxshear.bands.transfer import (
    INT_BOUND_FIXED_START,
    INT_BOUND_FREE,
    start_sentinel,
)
from jaxshear.core import rng
from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.lattice import DISORDERS, LATTICES, MIN_LENGTH, MIN_WIDTH, Lattice
from jaxshear.core.lattice import STEPS as STEPS_OF
from jaxshear.dynamics import Model

DTYPES = {"float32": jnp.float32, "float64": jnp.float64}


class PublicBand(NamedTuple):
    """The band of a public-layout field (see :func:`find_band`)."""

    rows: np.ndarray  # (L,) row y of the band in each column
    steps: np.ndarray  # (L - 1,) y-increment from column x to x + 1 (-1, 0 or +1)
    step_index: np.ndarray  # (L - 1,) index of that step in lattice.STEPS
    energy: float | int  # summed density along the band (L sites or L - 1 bonds)
    unwrapped: np.ndarray  # (L,) rows[0] + the cumulative steps: not reduced mod W


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _shape_rule(lattice: str, disorder: str, branches, segments) -> str:
    """The shapes find_band accepts, in words (the smallest lattices of lattice.py)."""
    if lattice == "hierarchical":
        return f"(s**n, b**n) = ({segments}**n, {branches}**n) with n >= 1"
    width = f"W >= {MIN_WIDTH[lattice]}" + (" even" if lattice == "tilted" else "")
    sizes = f"L >= {MIN_LENGTH}, {width}"
    if disorder == "bond":
        return f"(L - 1, W, {len(STEPS_OF[lattice])}) with {sizes}"
    return f"(L, W) with {sizes}"


def _lattice_of_field(arr: np.ndarray, lattice, disorder, branches, segments) -> Lattice:
    """The Lattice of a public-layout field, or one line naming its shape and the rule."""
    hier = lattice == "hierarchical"
    n_axes = 3 if (disorder == "bond" and not hier) else 2
    rule = _shape_rule(lattice, disorder, branches, segments)
    what = f"{disorder} disorder on the {lattice} lattice"
    if arr.ndim != n_axes:
        raise ValueError(
            f"density must have {n_axes} axes for {what}, shape {rule}; "
            f"got shape {_short(arr.shape)}"
        )
    if n_axes == 3:
        length, width, n_s = arr.shape[0] + 1, arr.shape[1], arr.shape[2]
        if n_s != len(STEPS_OF[lattice]):
            raise ValueError(
                f"density must have {len(STEPS_OF[lattice])} bonds per site on the {lattice} "
                f"lattice (last axis), shape {rule}; got {n_s} (shape {_short(arr.shape)})"
            )
    else:
        length, width = arr.shape
    try:
        return Lattice(lattice, disorder, length, width, branches, segments)
    except ValueError as err:
        shape_error = err
    # Raises the error if it is not about the shape (branches, segments): the smallest
    # lattice of this kind is valid whenever they are.
    if hier:
        Lattice(lattice, disorder, segments, branches, branches, segments)
    else:
        Lattice(lattice, disorder, MIN_LENGTH, MIN_WIDTH[lattice])
    raise ValueError(
        f"density: shape {_short(arr.shape)} does not fit {what}, which needs shape "
        f"{rule}: {shape_error}"
    ) from None


def _check_integer_sums(lat: Lattice, internal: np.ndarray, fixed_start: bool) -> None:
    """Refuse integer cells whose path sums could leave int64 (see INT_SENTINEL)."""
    top = max(int(internal.max()), -int(internal.min()))  # exact: Python integers
    n = lat.band_cells
    if lat.is_hierarchical:
        cells = f"n = N = {n} bonds on a band"
    elif lat.is_bond:
        cells = f"n = L - 1 = {n} bonds on a band"
    else:
        cells = f"n = L = {n} sites on a band"
    if fixed_start:
        if n * top < INT_BOUND_FIXED_START:
            return
        rule = "with a fixed start (start_row) must satisfy n * max|value| < 2**61"
    else:
        if n * top < INT_BOUND_FREE:
            return
        rule = "must satisfy n * max|value| < 2**63 (every path sum in int64)"
    raise ValueError(
        f"density: integer entries {rule} ({cells}); here max|value| = {top}, "
        f"n * max|value| = {n * top}"
    )


def _field_of(density, lattice, disorder, branches, segments, what: str):
    """The checked array and the Lattice of a public-layout field (``what``: the dtypes
    the caller takes, for the message), or one line naming the field, value and rule."""
    if lattice not in LATTICES:
        raise ValueError(f"lattice must be one of {LATTICES}, got {_short(lattice)}")
    if disorder not in DISORDERS:
        raise ValueError(f"disorder must be one of {DISORDERS}, got {_short(disorder)}")
    arr = np.asarray(density)
    if np.issubdtype(arr.dtype, np.bool_) or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise TypeError(f"density must hold real numbers ({what}), got dtype {arr.dtype}")
    return arr, _lattice_of_field(arr, lattice, disorder, branches, segments)


def _model_of(lat: Lattice, mode: str, objective, start_row, end_row, temperature=0.0):
    """The Model of a given field's layout: its lattice, objective, ends and temperature,
    each checked there once. It computes no observable, and its laws play no part (a
    given field is not drawn): one bit, so that no bound on the levels refuses a large
    lattice."""
    return Model(
        lat,
        Arithmetic(mode, 1),
        (),
        objective=objective,
        start_row=start_row,
        end_row=end_row,
        temperature=temperature,
    )


def _ground(lat, cost, start, end, inf):
    return solvers.solver(lat).ground(lat, cost, start, end, inf)


_ground_jit = jax.jit(_ground, static_argnums=(0, 2, 3))


def find_band(
    density,
    lattice: str = "square",
    disorder: str = "site",
    *,
    branches: int = 2,
    segments: int = 2,
    objective: str = "min",
    start_row: int | None = None,
    end_row: int | None = None,
) -> PublicBand:
    """The shear band of one density field: the minimal directed path spanning x.

    Parameters
    ----------
    density : array_like
        Public layout (see :mod:`jaxshear.core.lattice`): shape (L, W) for site disorder,
        (L - 1, W, S) for bond disorder; (s**n, b**n) bond costs on the hierarchical
        lattice (:mod:`jaxshear.bands.hierarchical`), with the smallest sizes of
        :data:`jaxshear.core.lattice.MIN_WIDTH`. Any finite real values; on the tilted
        lattice the cells that are not part of the lattice are ignored. Integer entries
        (signed or unsigned) must satisfy n * max|value| < 2**63, with n the cells of a
        band (L sites, L - 1 bonds, N on the hierarchical lattice), and n * max|value|
        < 2**61 with a fixed start; larger ones are refused.
    lattice : "square", "tilted" or "hierarchical"
    disorder : "site" or "bond" (the hierarchical lattice has bonds only)
    branches, segments : b and s of the hierarchical lattice.
    objective : "min" (default) or "max": the path of maximal summed density.
    start_row, end_row : fixed ends (point-to-line: start_row; point-to-point: both, at
        most L - 1 rows apart, periodic in W).

    Returns
    -------
    PublicBand with ``rows`` (L,), ``steps`` and ``step_index`` (L - 1,) and ``energy``.
    Sums are computed in the input's own floating dtype (float32 or float64, no
    quantization); integer inputs are summed exactly in int64 (within the bound above).
    Ties are broken by the rule in :mod:`jaxshear.bands.transfer` (on the hierarchical lattice:
    the smallest branch in every block, coarse blocks first). On the hierarchical lattice
    ``steps`` are the row differences and ``step_index`` is zero (a band is given by its
    rows there).
    """
    arr, lat = _field_of(
        density, lattice, disorder, branches, segments, "float32, float64 or integers of "
        "at most 64 bits"
    )  # fmt: skip
    if not np.issubdtype(arr.dtype, np.integer) and arr.dtype not in (np.float32, np.float64):
        raise TypeError(f"density must be float32, float64 or integer, got dtype {arr.dtype}")
    hier = lat.is_hierarchical
    model = _model_of(lat, "float64", objective, start_row, end_row)
    internal = lat.to_internal(arr)
    if np.issubdtype(internal.dtype, np.integer):
        _check_integer_sums(lat, internal, start_row is not None)
        internal = internal.astype(np.int64)  # exact: every entry is below 2**63
    elif not np.all(np.isfinite(internal)):
        raise ValueError("density must be finite on every cell of the lattice")
    start, end = model.ends
    cost = -internal if objective == "max" else internal
    inf = None
    if start is not None:
        integer = np.issubdtype(cost.dtype, np.integer)
        lo, hi = (int(cost.min()), int(cost.max())) if integer else (0, 0)
        inf = start_sentinel(lat.band_cells, lo, hi, integer)
    with jax.enable_x64(True):
        band = _ground_jit(lat, jnp.asarray(cost), start, end, inf)
        j, k, energy = (np.asarray(a) for a in (band.j, band.k, band.energy))
    x = np.arange(lat.length)
    k = k.astype(np.int64)
    rows = np.asarray(lat.rows(x, j.astype(np.int64)))
    steps = np.diff(rows) if hier else np.asarray(lat.steps)[k]
    energy = (-energy if objective == "max" else energy)[()].item()
    return PublicBand(
        rows=rows,
        steps=steps,
        step_index=k,
        energy=energy,
        unwrapped=rows[0] + np.concatenate([[0], np.cumsum(steps)]),
    )


def _gibbs_field(density, lattice, disorder, branches, segments, objective, start_row,
                 end_row, temperature, dtype):  # fmt: skip
    """(Model, internal cost of ``dtype``) of a field for its Gibbs measure: T > 0 (the
    Model checks T >= 0; T = 0 is the minimal path, find_band's)."""
    if dtype not in DTYPES:
        raise ValueError(f"dtype must be one of {tuple(DTYPES)}, got {_short(dtype)}")
    arr, lat = _field_of(density, lattice, disorder, branches, segments, "floats or integers")
    model = _model_of(lat, dtype, objective, start_row, end_row, temperature)
    if model.temperature == 0:
        raise ValueError(
            "temperature must be > 0 for a Gibbs measure (T = 0 is the minimal path: "
            f"find_band), got {temperature!r}"
        )
    internal = lat.to_internal(arr).astype(np.float64)
    if not np.all(np.isfinite(internal)):
        raise ValueError("density must be finite on every cell of the lattice")
    cost = (-internal if objective == "max" else internal).astype(DTYPES[dtype])
    return model, cost


def _log_z(lat, cost, t, start, end):
    return solvers.solver(lat).log_z(lat, cost, t, start, end)


_log_z_jit = jax.jit(_log_z, static_argnums=(0, 3, 4))


def partition_function(
    density,
    lattice: str = "square",
    disorder: str = "site",
    *,
    temperature: float,
    branches: int = 2,
    segments: int = 2,
    objective: str = "min",
    start_row: int | None = None,
    end_row: int | None = None,
    dtype: str = "float64",
) -> float:
    """log Z of one density field: Z = sum over the spanning directed paths of
    exp(-E(path) / T) (exp(+E / T) with objective "max"), E the summed density along the
    path (L sites or L - 1 bonds). The field's layout, lattices, disorders and fixed ends
    are those of :func:`jaxshear.find_band`; T > 0 (T = 0 is find_band's minimal path).
    Computed by the forward log-sum-exp scan in ``dtype`` ("float64" or "float32").
    The free energy per cell of the band is -T log Z / L."""
    model, cost = _gibbs_field(
        density, lattice, disorder, branches, segments, objective, start_row, end_row,
        temperature, dtype,
    )  # fmt: skip
    lat, (start, end) = model.lattice, model.ends
    with jax.enable_x64(True):
        return float(_log_z_jit(lat, jnp.asarray(cost), model.temperature, start, end))


class GibbsBands(NamedTuple):
    """Paths drawn from the Gibbs measure of one field (see :func:`sample_bands`)."""

    rows: np.ndarray  # (samples, L) row y of each path in each column
    step_index: np.ndarray  # (samples, L - 1) index of the step from x to x + 1
    energy: np.ndarray  # (samples,) the path's summed density
    log_z: float  # log Z of the field


def _sample(lat, cost, t, start, end, words):
    u = jax.vmap(lambda w: thermal.uniforms_of(w, cost.dtype))(words)
    bands = jax.vmap(lambda uu: solvers.solver(lat).gibbs(lat, cost, t, uu, start, end))(u)
    return bands.j, bands.k, bands.energy, bands.log_z[0]


_sample_jit = jax.jit(_sample, static_argnums=(0, 3, 4))


def sample_bands(
    density,
    lattice: str = "square",
    disorder: str = "site",
    *,
    temperature: float,
    samples: int = 1,
    seed: int = 0,
    branches: int = 2,
    segments: int = 2,
    objective: str = "min",
    start_row: int | None = None,
    end_row: int | None = None,
    dtype: str = "float64",
) -> GibbsBands:
    """``samples`` paths drawn independently from the Gibbs measure of one field,
    P(path) = exp(-E(path) / T) / Z (exp(+E / T) with objective "max"), by the forward
    scan of :func:`partition_function` and a backward sampling. Draw i uses the words of
    (seed, i) (:func:`jaxshear.core.rng.thermal_words`, step 0): the same paths for any
    ``samples`` covering i, and, in float32 and float64, the same words."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= rng.MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, 2**63 - 1], got {seed!r}")
    model, cost = _gibbs_field(
        density, lattice, disorder, branches, segments, objective, start_row, end_row,
        temperature, dtype,
    )  # fmt: skip
    lat, (start, end), t = model.lattice, model.ends, model.temperature
    with jax.enable_x64(True):
        keys = jax.vmap(lambda i: rng.sample_key(jnp.int64(seed), i))(jnp.arange(samples))
        count = solvers.solver(lat).draws(lat)
        words = jax.vmap(lambda k: rng.thermal_words(k, 0, count))(keys)
        j, k, energy, log_z = (
            np.asarray(a) for a in _sample_jit(lat, jnp.asarray(cost), t, start, end, words)
        )
    x = np.arange(lat.length)
    rows = np.asarray(lat.rows(x[None, :], j.astype(np.int64)))
    energy = -energy if objective == "max" else energy
    return GibbsBands(
        rows=rows,
        step_index=k.astype(np.int64),
        energy=energy.astype(np.float64),
        log_z=float(log_z),
    )
