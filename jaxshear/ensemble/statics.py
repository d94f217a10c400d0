"""Statics: the bands of many independent random fields, without dynamics."""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxshear.dynamics import Model
from jaxshear.ensemble.hostloop import Ensemble
from jaxshear.ensemble.keywords import (
    EXECUTION_KEYS,
    MODEL_KEYS,
    check_keywords,
    make_model,
    refuse_both,
    settings_of,
)
from jaxshear.ensemble.options import Execution


@dataclasses.dataclass(frozen=True)
class GroundStates:
    """Ground states of independent fields: energy (S,) float64 (the band's summed
    density, exact while it fits float64), displacement (S,) int64 (unwrapped y(L - 1) -
    y(0); zero on the hierarchical lattice), samples (S,), info."""

    energy: np.ndarray
    displacement: np.ndarray
    samples: np.ndarray
    info: dict


def ground_states(
    lattice="square",
    disorder="site",
    size=None,
    *,
    samples=1,
    seed=0,
    execution: Execution | None = None,
    first_sample=0,
    **keywords,
) -> GroundStates:
    """The band of many independent random fields, without dynamics (a zero-step run:
    one forward sweep and backtrack per sample); statics for, e.g., directed-polymer
    theory. ``lattice``: a lattice name, with the model's keywords of :func:`simulate`
    (length, width, initial, objective, start_row, end_row, arithmetic, bits, ...), or a
    validated Model (its observables are replaced by the band's density and
    displacement). ``execution`` or its keywords (batch_size, chunk, devices, ...)."""
    check_keywords("ground_states", keywords, set(MODEL_KEYS) | set(EXECUTION_KEYS))
    model_kw = {k: v for k, v in keywords.items() if k in MODEL_KEYS}
    if "observables" in model_kw:
        raise TypeError(
            "ground_states() records the band's density and displacement: remove observables"
        )
    if isinstance(lattice, Model):
        refuse_both(
            "the model",
            "ground_states(model, ...)",
            {"disorder": disorder, "size": size, **model_kw},
        )
        base = lattice
    else:
        base = make_model(lattice, disorder, size, **model_kw)
    hier = base.lattice.is_hierarchical
    obs = ("band_density",) if hier else ("band_density", "band_displacement")
    model = dataclasses.replace(base, observables=obs)
    ens = Ensemble(
        model,
        samples=samples,
        steps=0,
        seed=seed,
        execution=settings_of(Execution, execution, "execution", keywords),
        first_sample=first_sample,
        keep_states=False,
    )
    ens.run()
    model = ens.model
    k, c2 = model.grid
    n = model.lattice.band_cells
    sums, disp = [], []
    for i in range(len(ens.ranges)):
        run = ens.runs[i]
        rec = run.tables()
        sums.append(rec.value["band_sum"][: run.keep, 0])
        if not hier:
            disp.append(rec.value["displacement"][: run.keep, 0])
    level_sums = np.concatenate(sums)
    energy = np.array([(2 * int(s) + c2 * n) / 2 ** (k + 1) for s in level_sums])
    displacement = (
        np.concatenate(disp).astype(np.int64) if disp else np.zeros(level_sums.size, np.int64)
    )
    return GroundStates(
        energy=energy, displacement=displacement, samples=ens.ids, info=ens.result().info
    )
