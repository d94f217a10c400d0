"""The built-in observables: the paper's (Figs. 2-3), the two-time ones of aging, those
of the band at finite temperature and those of its walls, in canonical order."""

from __future__ import annotations

from jaxshear.dynamics.observables.base import Derived, Dim, Observable, Panel
from jaxshear.dynamics.observables.carries import (
    AGE_BINS,
    PREVIOUS_BAND,
    REFRESH_COUNTS,
    REFRESH_K,
    REFRESH_TIMES,
    TOTAL,
    WAITING_BANDS,
    WAITING_FIELDS,
    _age_histogram,
    _correlation,
    _correlation_bound,
    _correlation_moments,
    correlation_value,
)
from jaxshear.dynamics.observables.records import (
    _displacement,
    _from_waiting_times,
    _hamming,
    _is_jump,
    _jump,
    _law_mean,
    _limit,
    _overlap,
    _waiting_dims,
    band_hash,
    density_of,
    not_per_cell,
    per_cell,
    per_position,
    per_step,
    per_step_and_column,
)
from jaxshear.dynamics.observables.thermal import (
    _energy_excess,
    _free_energy,
    _free_energy_bound,
    free_energy_bits,
    free_energy_value,
    per_band_cell_density,
)
from jaxshear.dynamics.observables.walls import (
    COUNT_DIMS,
    OFFSET,
    SIDE,
    WALL_COUNTS,
    _wall_density,
    check_walls,
)

BUILTIN = (
    Observable(
        "mean_density",
        "mean density of the cells off the shear band",
        "1",
        "Fig. 2 (as 1 - <rho>)",
        record="offband_sum",
        compute=lambda step: step.carry["total"] - step.band_sum,
        value=density_of("off_cells"),
        carries=(TOTAL,),
        derived=(
            Derived(
                "mean_density_deficit",
                _limit,
                lambda ref: (
                    f"distance of the mean density off the band from its limit "
                    f"{ref:g} (the support's sup when minimising, inf when maximising)"
                ),
            ),
        ),
        panel=Panel(
            "observables",
            r"$1 - \langle\rho\rangle$",
            transform=lambda m, n: 1 - m,
            relabel=lambda lo, hi, mean, objective: (
                rf"${hi:g} - \langle\rho\rangle$"
                if objective == "min"
                else rf"$\langle\rho\rangle - {lo:g}$"
            ),
        ),
    ),
    Observable(
        "hamming_distance",
        "Hamming distance between successive shear bands: the number of positions "
        "where they differ (columns for sites, bond positions for bonds)",
        "1",
        "Fig. 3a",
        record="hamming",
        compute=_hamming,
        value=per_step,
        carries=(PREVIOUS_BAND,),
        missing_at_zero=True,
        panel=Panel(
            "observables",
            r"$d / N$",
            transform=lambda m, n: m / n,
            error=lambda s, n: s / n,
        ),
    ),
    Observable(
        "band_density",
        "mean density along the shear band before its refresh",
        "1",
        "Fig. 3b (as 0.5 - rho_SB)",
        record="band_sum",
        compute=lambda step: step.band_sum,
        value=density_of("band_cells"),
        derived=(
            Derived(
                "band_density_excess",
                _law_mean,
                lambda ref: (
                    f"mean of the law ({ref:g}) minus the band's mean density "
                    "(negated when maximising)"
                ),
            ),
        ),
        panel=Panel(
            "observables",
            r"$0.5 - \rho_{SB}$",
            yscale="symlog",
            transform=lambda m, n: 0.5 - m,
            relabel=lambda lo, hi, mean, objective: (
                rf"${mean:.4g} - \rho_{{SB}}$"
                if objective == "min"
                else rf"$\rho_{{SB}} - {mean:.4g}$"
            ),
        ),
    ),
    Observable(
        "band_jump",
        "mean shortest periodic displacement between successive shear bands, in rows "
        "(lattice spacings in y) per column",
        "1",
        "text: jumps of the band get smaller as time grows",
        record="jump",
        compute=_jump,
        value=per_step_and_column,
        carries=(PREVIOUS_BAND,),
        missing_at_zero=True,
        lattices=("square", "tilted"),
    ),
    Observable(
        "band_displacement",
        "transverse displacement of the shear band in rows (lattice spacings in y), "
        "unwrapped: y(L - 1) - y(0) summed over its steps",
        "1",
        "none (KPZ: its spread grows as L**(2/3) for the ground state)",
        record="displacement",
        compute=_displacement,
        value=per_step,
        lattices=("square", "tilted"),
    ),
    Observable(
        "band_hash",
        "hash of the shear band's cells (a diagnostic to compare trajectories)",
        "1",
        "none: sum over x of (c_x + 1) * 16807**x mod 2**31 - 1, c_x the band's cell",
        record="hash",
        compute=lambda step: band_hash(step.lattice, step.band),
        value=per_step,
    ),
)
AGING = (
    Observable(
        "band_overlap",
        "band overlap q(t_w, t): the fraction of the band's positions (columns for sites, "
        "bond positions for bonds) where B_t coincides with B_{t_w}",
        "1",
        "none (two-time quantity: the aging of the title)",
        record="overlap",
        compute=_overlap,
        value=per_position,
        carries=(WAITING_BANDS,),
        dims=_waiting_dims,
        first_step=_from_waiting_times,
        waiting_times=True,
        panel=Panel("aging", "q", against_tw=True),
    ),
    Observable(
        "jump_rate",
        "rate of jumps per step: steps where the shear band differs from the previous one "
        "at more than half of its positions (Hamming distance > positions / 2)",
        "1",
        "text: the jump probability decreases faster than exponentially with the density",
        record="jumps",
        compute=_is_jump,
        value=per_step,
        carries=(PREVIOUS_BAND,),
        missing_at_zero=True,
    ),
    Observable(
        "persistence",
        "persistence p(t_w, t): the fraction of the cells not refreshed in the steps "
        "t_w..t-1 (the field at t has had t refreshes)",
        "1",
        "none (two-time quantity: the age of the material)",
        record="not_persistent",
        compute=lambda step: step.carry["refreshed_since"],
        value=not_per_cell,
        carries=(REFRESH_TIMES,),
        dims=_waiting_dims,
        first_step=_from_waiting_times,
        waiting_times=True,
    ),
    Observable(
        "age_distribution",
        "distribution of the cells' ages (steps since their last refresh, t + 1 for a "
        "cell not refreshed yet): the fraction of the cells with ages in [2**b, 2**(b+1))",
        "1",
        "text: an inhomogeneous aging of the material",
        record="age_histogram",
        compute=_age_histogram,
        value=per_cell,
        carries=(REFRESH_TIMES,),
        dims=(Dim("age_bin", AGE_BINS, "lower edge 2**b of the age bin [2**b, 2**(b+1))"),),
        at_points=True,
    ),
    Observable(
        "refresh_count",
        "the fraction of the cells refreshed at least k times in the steps 0..t-1",
        "1",
        "text: until on average all sites have been refreshed a few times, a number of "
        "time steps of the order of N",
        record="refreshed_at_least",
        compute=lambda step: step.carry["refreshed_at_least"],
        value=per_cell,
        carries=(REFRESH_COUNTS,),
        dims=(Dim("refreshes", REFRESH_K, "k: the cells refreshed at least k times"),),
    ),
    Observable(
        "density_correlation",
        "two-time density correlation C(t_w, t): the connected correlation over the "
        "lattice's cells of the density at t_w and at t, normalised by its value at t = t_w",
        "1",
        "none (two-time quantity: the aging of the density field)",
        record="density_moments",
        compute=_correlation,
        value=correlation_value,
        carries=(WAITING_FIELDS,),
        dims=_waiting_dims,
        first_step=_from_waiting_times,
        waiting_times=True,
        at_points=True,
        moments=_correlation_moments,
        bound=_correlation_bound,
        panel=Panel("aging", "C"),
    ),
)


THERMAL = (
    Observable(
        "band_energy_excess",
        "the shear band's summed density minus the minimal path's (the ground state of the "
        "same field), per band cell: 0 at temperature 0, the thermal excess at T > 0 (the "
        "maximal path's minus the band's when maximising)",
        "1",
        "none (finite temperature)",
        record="energy_excess",
        compute=_energy_excess,
        value=per_band_cell_density,
        bound=lambda model: model.lattice.band_cells * model.max_level,
    ),
    Observable(
        "free_energy",
        "free energy of the field per column, -T ln Z / L, Z the sum over the spanning "
        "directed paths of exp(-E / T) (E: a path's summed density): the minimal path's "
        "summed density per column at T = 0 (with objective max, +T ln Z / L, Z the sum of "
        "exp(+E / T): the maximal path's at T = 0)",
        "1",
        "none (finite temperature)",
        record="free_energy_fixed",
        compute=_free_energy,
        value=free_energy_value,
        bound=lambda model: _free_energy_bound(model) * 2 ** free_energy_bits(model),
    ),
)
WALLS = (
    Observable(
        "wall_density",
        "mean density of the band's walls: the cells 1, 2 and 3 compact sites above "
        "(plus) and below (minus) the band's site in each column (rows on the square "
        "lattice, the column's own sites on the tilted one), and the lower side (weaker), "
        "in the field the band was found in",
        "1",
        "text: the band sits in a canyon of low density between denser walls",
        record="wall_sums",
        compute=_wall_density,
        value=density_of("band_cells"),
        dims=(OFFSET, SIDE),
        lattices=("square", "tilted"),
        check=check_walls,
    ),
    Observable(
        "wall_jumps",
        "joint counts over the steps 1..t-1 of the wall density (of the previous band "
        "B_(t-1) or of the band B_t, in the field B_t was drawn from: wall_density's "
        "walls) in bins of width 1/32 and of the jumps of B_t (jump_rate's definition), "
        "exact integers",
        "1",
        "text: the band jumps when a wall gets weaker",
        record="wall_jump_counts",
        compute=lambda step: step.carry["wall_counts"],
        value=per_step,  # at a grid point: the counts as they are (count 1)
        carries=(PREVIOUS_BAND, WALL_COUNTS),
        dims=COUNT_DIMS,
        lattices=("square", "tilted"),
        check=check_walls,
        at_points=True,
    ),
)
BUILTIN = BUILTIN + AGING + THERMAL + WALLS
NAMES = tuple(o.name for o in BUILTIN)  # the built-in observables
DEFAULT = ("mean_density", "hamming_distance", "band_density")  # the paper's figures
