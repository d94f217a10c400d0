"""The registry of observables by name (read-only: :data:`OBSERVABLES`), resolved once
where a model is made, and the values of summed records."""

from __future__ import annotations

import contextlib
import types
import warnings

import numpy as np

from jaxshear.dynamics.observables.base import Carry, Dim, Observable
from jaxshear.dynamics.observables.builtin import BUILTIN, NAMES

# The registry, in canonical order (the order of registration), and its read-only view:
# names are resolved to definitions here, at the edges (a scene's TOML, jaxshear.model);
# a model then holds the definitions themselves.
_REGISTRY: dict[str, Observable] = {o.name: o for o in BUILTIN}
OBSERVABLES = types.MappingProxyType(_REGISTRY)
_SEEN: dict[str, Observable] = dict(_REGISTRY)  # every definition a name has had


def names() -> tuple[str, ...]:
    """The registered observables in canonical order."""
    return tuple(_REGISTRY)


def carry_list(observables) -> tuple[Carry, ...]:
    """The carries the observables read, in the order they first name them; two carries
    under one name must be one definition (their leaves name the checkpoint's arrays)."""
    out: dict[str, Carry] = {}
    for o in observables:
        for c in o.carries:
            if not isinstance(c, Carry):
                raise TypeError(
                    f"observable {o.name}: carries must be Carry definitions, got {c!r}"
                )
            if out.setdefault(c.name, c) is not c:
                raise ValueError(
                    f"observables: two carries are named {c.name!r} (one read by {o.name}); "
                    "a carry's name must be unique"
                )
    return tuple(out.values())


def register(observable: Observable) -> None:
    """Add an observable (its carries are part of it): from now on scenes and
    :func:`jaxshear.model` know its name. Its name and its record must not be registered;
    a name registered before with another definition (and unregistered since) is taken
    with a warning: models made before keep the definition they were made with."""
    if not isinstance(observable, Observable):
        raise TypeError(f"register: expected an Observable, got {type(observable).__name__}")
    if observable.name in _REGISTRY:
        raise ValueError(f"register: observable {observable.name!r} is already registered")
    if observable.record in {o.record for o in _REGISTRY.values()}:
        raise ValueError(f"register: record {observable.record!r} is already registered")
    carry_list((*_REGISTRY.values(), observable))  # carry names stay unique
    before = _SEEN.get(observable.name)
    if before is not None and before != observable:
        warnings.warn(
            f"register: {observable.name!r} was registered before with another definition; "
            "models made before keep theirs, new ones get this one",
            UserWarning,
            stacklevel=2,
        )
    _SEEN[observable.name] = observable
    _REGISTRY[observable.name] = observable


def unregister(name: str) -> None:
    """Remove an observable registered with :func:`register` (the built-in ones stay)."""
    if name in NAMES:
        raise ValueError(f"unregister: {name!r} is built in")
    _REGISTRY.pop(name)


@contextlib.contextmanager
def registered(observable: Observable):
    """The observable registered for the duration of a ``with`` block."""
    register(observable)
    try:
        yield observable
    finally:
        unregister(observable.name)


def resolve(requested, lattice=None) -> tuple[Observable, ...]:
    """The definitions of the requested observables (names, looked up in the registry, or
    :class:`Observable` definitions) in canonical order: the registry's order, then
    definitions not registered in the order given. Checks that none repeats, that each
    is defined on ``lattice`` (if given) and that two observables do not give one
    dimension different coordinates."""
    if isinstance(requested, str | Observable):
        requested = (requested,)
    requested = tuple(requested)
    known = names()
    found = []
    for i, n in enumerate(requested):
        if isinstance(n, Observable):
            found.append(n)
        elif isinstance(n, str) and n in _REGISTRY:
            found.append(_REGISTRY[n])
        elif isinstance(n, str):
            raise ValueError(f"observables: unknown observable {n!r}; known: {known}")
        else:
            raise ValueError(
                f"observables[{i}] must be an observable's name or an Observable, got {n!r}"
            )
    listed = [o.name for o in found]
    if len(set(listed)) != len(listed):
        raise ValueError(f"observables must not repeat, got {tuple(listed)}")
    order = {name: i for i, name in enumerate(known)}
    found.sort(key=lambda o: (order.get(o.name, len(order)), listed.index(o.name)))
    if lattice is not None:
        undefined = [
            o.name for o in found if o.lattices is not None and lattice.kind not in o.lattices
        ]
        if undefined:
            verb = "is" if len(undefined) == 1 else "are"
            where = sorted({k for o in found if o.name in undefined for k in o.lattices})
            why = (
                "its rows are not periodic steps"
                if lattice.kind == "hierarchical"
                else f"defined on: {', '.join(where)}"
            )
            raise ValueError(
                f"observables: {' and '.join(undefined)} {verb} not defined on the "
                f"{lattice.kind} lattice ({why})"
            )
        for o in found:
            if o.check is not None:
                o.check(lattice)
    dims: dict[str, Dim] = {}
    for o in found:
        if callable(o.dims):
            continue  # set by the model (checked where the model is made)
        for d in o.dims:
            if dims.setdefault(d.name, d).values != d.values:
                raise ValueError(
                    f"observables: {o.name} gives dimension {d.name!r} the coordinates "
                    f"{d.values}, another observable {dims[d.name].values}"
                )
    carry_list(found)
    return tuple(found)


def defined_on(lattice) -> tuple[str, ...]:
    """The registered observables defined on ``lattice`` (its kind, disorder and width),
    in canonical order: "every observable" of a model on that lattice."""

    def defined(o: Observable) -> bool:
        if o.lattices is not None and lattice.kind not in o.lattices:
            return False
        try:
            if o.check is not None:
                o.check(lattice)
        except ValueError:
            return False
        return True

    return tuple(o.name for o in _REGISTRY.values() if defined(o))


def check_observables(requested, lattice=None) -> tuple[str, ...]:
    """Validated observable names in canonical order (see :func:`resolve`)."""
    return tuple(o.name for o in resolve(requested, lattice))


def to_value(obs: Observable, raw_sum, count, model) -> np.ndarray:
    """Mean over ``count`` steps of the observable ``obs`` of ``model`` from its summed raw
    record (float64).

    raw_sum: integer sums over the steps of the record, (sample, point, *dims) (any array
    of ints, Python ints included), with a last axis of moments for an observable that has
    them (its value reduces them); count: number of steps (>= 1), a scalar or one per
    point. Each ratio is formed in Python integers and rounded once, so it is exact to the
    last bit whatever the size.
    """
    value = obs.value
    raw = np.asarray(raw_sum, dtype=object)
    shape = raw.shape[:-1] if obs.moments else raw.shape
    counts = np.asarray(count, dtype=object)
    if counts.ndim == 1:  # one per point: axis 1 of raw
        counts = counts.reshape((1, -1) + (1,) * (len(shape) - 2))
    counts = np.broadcast_to(counts, shape)
    if obs.moments:
        out = np.empty(shape, dtype=np.float64)
        for idx in np.ndindex(*shape):
            out[idx] = value(tuple(int(v) for v in raw[idx]), int(counts[idx]), model)
        return out
    ratio = np.frompyfunc(lambda r, c: value(int(r), int(c), model), 2, 1)
    return ratio(raw, counts).astype(np.float64)
