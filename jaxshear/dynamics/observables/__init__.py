"""The observables, as one registry: each :class:`Observable` entry says what it is (name,
long name, units, where the paper shows it), what it needs carried across steps (a
:class:`Carry`), how its exact integer record of one step is computed, its extra
dimensions, how its records reduce to values on the host and the variables derived from
it. The compiled step, the recorder, the results, the netCDF file and the checkpoints all
read a model's definitions, so that adding an observable is one :func:`register` call (or
one entry in :data:`BUILTIN`). What each observable is: docs/model.md ("Time and
observables"); how to add one: docs/api.md ("Adding an observable").

The modules: :mod:`.base` (the framework), :mod:`.carries` (the built-in carries and the
correlation's exact arithmetic), :mod:`.records` (the built-in records and values),
:mod:`.thermal` (the finite-temperature observables), :mod:`.builtin` (the entries, in
canonical order), :mod:`.registry` (names -> definitions, values of summed records).
"""

from jaxshear.dynamics.observables.base import (
    Carry,
    Derived,
    Dim,
    Observable,
    Panel,
    Step,
)
from jaxshear.dynamics.observables.builtin import (
    AGING,
    BUILTIN,
    DEFAULT,
    NAMES,
    THERMAL,
)
from jaxshear.dynamics.observables.carries import (
    AGE_BINS,
    INT64_MAX,
    PREVIOUS_BAND,
    REFRESH_COUNTS,
    REFRESH_K,
    REFRESH_TIMES,
    TOTAL,
    WAITING_BANDS,
    WAITING_FIELDS,
    correlation_value,
    level_split,
    slot_dtype,
)
from jaxshear.dynamics.observables.records import (
    HASH_BASE,
    HASH_PRIME,
    JUMP_FRACTION,
    band_hash,
    density_of,
    not_per_cell,
    per_cell,
    per_position,
    per_step,
    per_step_and_column,
)
from jaxshear.dynamics.observables.registry import (
    OBSERVABLES,
    carry_list,
    check_observables,
    defined_on,
    names,
    register,
    registered,
    resolve,
    to_value,
    unregister,
)
from jaxshear.dynamics.observables.thermal import (
    free_energy_bits,
    free_energy_form,
    free_energy_value,
    log_paths,
    per_band_cell_density,
)

__all__ = [
    "AGE_BINS",
    "AGING",
    "BUILTIN",
    "DEFAULT",
    "HASH_BASE",
    "HASH_PRIME",
    "INT64_MAX",
    "JUMP_FRACTION",
    "NAMES",
    "OBSERVABLES",
    "PREVIOUS_BAND",
    "REFRESH_COUNTS",
    "REFRESH_K",
    "REFRESH_TIMES",
    "THERMAL",
    "TOTAL",
    "WAITING_BANDS",
    "WAITING_FIELDS",
    "Carry",
    "Derived",
    "Dim",
    "Observable",
    "Panel",
    "Step",
    "band_hash",
    "carry_list",
    "check_observables",
    "correlation_value",
    "defined_on",
    "density_of",
    "free_energy_bits",
    "free_energy_form",
    "free_energy_value",
    "level_split",
    "log_paths",
    "names",
    "not_per_cell",
    "per_band_cell_density",
    "per_cell",
    "per_position",
    "per_step",
    "per_step_and_column",
    "register",
    "registered",
    "resolve",
    "slot_dtype",
    "to_value",
    "unregister",
]
