"""jaxshear: JAX ensemble simulator for the shear-band model of Torok, Krishnamurthy,
Kertesz and Roux, Phys. Rev. Lett. 84, 3851 (2000).

Public API (everything else may change):

- :func:`find_band`: the band (minimal directed path) of one density field.
- :func:`simulate`: an ensemble of the band-refresh dynamics, observables on a time grid.
- :func:`time_grid`: the recording grid.
- constants ``LATTICES``, ``DISORDERS``, ``STEPS``, ``MODES``, ``OBSERVABLES``.
"""

from jaxshear.arithmetic import DEFAULT_BITS, MODES
from jaxshear.ensemble import EnsembleResult, simulate
from jaxshear.lattice import DISORDERS, LATTICES, MIN_LENGTH, MIN_WIDTH, STEPS
from jaxshear.observables import OBSERVABLES
from jaxshear.recording import time_grid
from jaxshear.transfer import PublicBand, find_band

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_BITS",
    "DISORDERS",
    "LATTICES",
    "MIN_LENGTH",
    "MIN_WIDTH",
    "MODES",
    "OBSERVABLES",
    "STEPS",
    "EnsembleResult",
    "PublicBand",
    "__version__",
    "find_band",
    "simulate",
    "time_grid",
]
