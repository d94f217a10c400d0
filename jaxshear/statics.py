"""Statics: the bands of many independent random fields, without dynamics."""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxshear.hostloop import Ensemble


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
    lattice="square", disorder="site", size=None, *, samples=1, seed=0, **kw
) -> GroundStates:
    """The band of many independent random fields, without dynamics (a zero-step run:
    one forward sweep and backtrack per sample). Keyword arguments as for
    :func:`simulate` (length, width, initial, objective, start_row, end_row, arithmetic,
    bits, batch_size, devices, ...); statics for, e.g., directed-polymer theory."""
    hier = lattice == "hierarchical"
    obs = ("band_density",) if hier else ("band_density", "band_displacement")
    ens = Ensemble(
        lattice,
        disorder,
        size,
        samples=samples,
        steps=0,
        seed=seed,
        observables=obs,
        keep_states=False,
        **kw,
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
