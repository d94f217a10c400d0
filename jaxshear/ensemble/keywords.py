""":func:`jaxshear.model` (the validated :class:`jaxshear.dynamics.Model` from keywords)
and the keyword form of :func:`jaxshear.ground_states` (its Model and
:class:`jaxshear.ensemble.options.Execution` built from keywords, and the refusal of
keywords that a Model or Execution given instead would ignore)."""

from __future__ import annotations

import dataclasses
import inspect

from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.distributions import UNIFORM, Family
from jaxshear.core.lattice import lattice_of
from jaxshear.dynamics import Model
from jaxshear.dynamics.observables import DEFAULT
from jaxshear.ensemble.options import Execution, Record


def family_of(spec, where: str) -> Family:
    """A Family from a Family, a family name, or a dict {"family": name, **params}."""
    if spec is None:
        return UNIFORM
    if isinstance(spec, Family):
        return spec
    if isinstance(spec, str):
        return Family.make(spec, where=where)
    if isinstance(spec, dict):
        params = dict(spec)
        return Family.make(params.pop("family", "uniform"), where=where, **params)
    raise TypeError(f"{where} must be a distribution name, a dict or a Family, got {spec!r}")


def make_model(
    lattice="square",
    disorder="site",
    size=None,
    *,
    length=None,
    width=None,
    arithmetic="exact",
    bits=None,
    observables=DEFAULT,
    branches=2,
    segments=2,
    initial=None,
    refresh=None,
    objective="min",
    start_row=None,
    end_row=None,
    waiting_times=(),
    temperature=0.0,
    refresh_width=0,
) -> Model:
    """``jaxshear.model``: the validated :class:`~jaxshear.dynamics.Model` from keywords
    (also the model of the keyword form of :func:`jaxshear.ground_states`).

    lattice, disorder, size: the lattice (size N: L = W = N; the hierarchical lattice:
    N = s**n), or ``length`` and ``width``; ``branches``, ``segments``: b and s of the
    hierarchical lattice. ``arithmetic``, ``bits``: the mode and the density bit depth
    (:mod:`jaxshear.core.arithmetic`). ``observables``: names in ``jaxshear.OBSERVABLES``
    or Observable definitions (only these are computed). ``initial``, ``refresh``: the
    laws (a name, a dict {"family": name, **parameters} or a Family; refresh defaults to
    initial, both to uniform on [0, 1)). ``objective``: "min" (the model) or "max".
    ``start_row``, ``end_row``: fixed ends (point-to-line, point-to-point).
    ``waiting_times``: the t_w of the two-time observables, in steps. ``temperature``:
    T >= 0 (T > 0: the Gibbs band). ``refresh_width``: the refresh zone's w
    (:mod:`jaxshear.dynamics.refresh`). Every rule is checked by the Model."""
    return Model(
        lattice_of(lattice, disorder, size, length, width, branches, segments),
        Arithmetic(arithmetic, bits),
        tuple(observables),
        initial=family_of(initial, "initial"),
        refresh=family_of(initial if refresh is None else refresh, "refresh"),
        objective=objective,
        start_row=start_row,
        end_row=end_row,
        waiting_times=waiting_times,
        temperature=temperature,
        refresh_width=refresh_width,
    )


# the model's keywords of the keyword form (those of make_model after the lattice, disorder
# and size), and keyword -> field of the Record and of the Execution
MODEL_KEYS = tuple(inspect.signature(make_model).parameters)[3:]
RECORD_KEYS = {
    "linear_until": "linear_until",
    "points_per_decade": "points_per_decade",
    "snapshot_steps": "snapshot_steps",
    "snapshot_samples": "snapshot_samples",
    "return_final": "final",
}
EXECUTION_KEYS = {f.name: f.name for f in dataclasses.fields(Execution)}

# every keyword's default, from the signature and the fields it stands for
_DEFAULTS = {
    **{k: p.default for k, p in inspect.signature(make_model).parameters.items()},
    **{k: Record.__dataclass_fields__[f].default for k, f in RECORD_KEYS.items()},
    **{k: Execution.__dataclass_fields__[f].default for k, f in EXECUTION_KEYS.items()},
}


def refuse_both(what: str, form: str, given: dict) -> None:
    """Refuse keywords that the object given instead would ignore (those left at their
    defaults are harmless)."""

    def same(a, b):
        try:
            return a is b or bool(a == b)
        except (TypeError, ValueError):  # arrays
            return False

    clash = sorted(k for k, v in given.items() if not same(v, _DEFAULTS[k]))
    if clash:
        raise TypeError(f"{form} takes {what}'s parameters from {what}: remove {', '.join(clash)}")


def settings_of(cls, given, name: str, keywords: dict):
    """The Record or Execution: ``given``, or one made from the keyword form's keywords."""
    keys = RECORD_KEYS if cls is Record else EXECUTION_KEYS
    mine = {k: v for k, v in keywords.items() if k in keys}
    if given is None:
        return cls(**{keys[k]: v for k, v in mine.items()})
    if not isinstance(given, cls):
        raise TypeError(f"{name} must be a jaxshear {cls.__name__}, got {type(given).__name__}")
    refuse_both(f"the {name}", f"ground_states(..., {name}=...)", mine)
    return given


def check_keywords(function: str, keywords: dict, allowed=None) -> None:
    """Refuse keywords that none of the model, record and execution take."""
    allowed = (
        set(MODEL_KEYS) | set(RECORD_KEYS) | set(EXECUTION_KEYS) if allowed is None else allowed
    )
    unknown = sorted(set(keywords) - set(allowed))
    if unknown:
        raise TypeError(f"{function}() got unexpected keyword arguments: {', '.join(unknown)}")
