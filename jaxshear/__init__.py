"""jaxshear: JAX ensemble simulator for the shear-band model of Torok, Krishnamurthy,
Kertesz and Roux, Phys. Rev. Lett. 84, 3851 (2000).

Public API (everything else may change):

- :class:`Scene` (with :class:`Grid`, :class:`Snapshots`, :class:`Distribution`): one
  declarative experiment, validated, read from and written to TOML; :func:`default_scene`.
- :func:`run`: run a scene; returns an xarray Dataset (and writes it to netCDF); with
  ``client=`` its parts run as tasks on a Dask cluster (:mod:`jaxshear.dask.cluster`).
- :func:`open_result`, :func:`scene_of`, :func:`write_netcdf`: result files.
- :func:`simulate`: the array-level ensemble entry point (NumPy results), with a
  :class:`Model` (the physics: ``Scene.model(N)`` or :func:`model`), a :class:`Record`
  (what to record) and an :class:`Execution` (batch size, chunk, devices, memory budget,
  progress).
- :func:`find_band`: the band (minimal directed path) of one density field.
- :func:`ground_states`: the bands of many independent fields, no dynamics (statics).
- :func:`partition_function`, :func:`sample_bands`: log Z of one field at a temperature
  T > 0 and paths drawn from its Gibbs measure (:mod:`jaxshear.ensemble.fields`).
- :func:`time_grid`: the recording grid.
- :func:`use_cpu_cores`: one JAX CPU device per core (call before JAX starts).
- constants ``LATTICES``, ``DISORDERS``, ``STEPS``, ``MIN_LENGTH``, ``MIN_WIDTH``,
  ``MODES``, ``DEFAULT_BITS``, ``OBSERVABLES``.

Documentation: README.md and docs/ (docs/api.md for this API).
"""

from jaxshear._version import __version__
from jaxshear.core.arithmetic import DEFAULT_BITS, MODES
from jaxshear.core.devices import set_default_xla_flags, use_cpu_cores
from jaxshear.core.lattice import DISORDERS, LATTICES, MIN_LENGTH, MIN_WIDTH, STEPS
from jaxshear.dynamics import Model
from jaxshear.dynamics.observables import DEFAULT as DEFAULT_OBSERVABLES
from jaxshear.dynamics.observables import OBSERVABLES
from jaxshear.dynamics.recording import time_grid
from jaxshear.ensemble.fields import (
    GibbsBands,
    PublicBand,
    find_band,
    partition_function,
    sample_bands,
)
from jaxshear.ensemble.keywords import make_model as model
from jaxshear.ensemble.options import Checkpointing, Execution, Record
from jaxshear.ensemble.simulation import EnsembleResult, GroundStates, ground_states, simulate
from jaxshear.files.scene import Scene, default_scene
from jaxshear.files.tables import Distribution, Grid, SceneError, Snapshots

set_default_xla_flags()  # before JAX starts its backends (docs/speed.md)

# The xarray/netCDF layer loads on first use, so that the numerical core (and a GPU
# benchmark) works without xarray or netCDF4 installed.
_LAZY = {
    "open_result": "jaxshear.files.netcdf",
    "scene_of": "jaxshear.files.io",
    "write_netcdf": "jaxshear.files.netcdf",
    "run": "jaxshear.dask.cluster",  # in this process (jaxshear.runs.runner.run) or on Dask
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'jaxshear' has no attribute {name!r}")


__all__ = [
    "DEFAULT_BITS",
    "DEFAULT_OBSERVABLES",
    "DISORDERS",
    "LATTICES",
    "MIN_LENGTH",
    "MIN_WIDTH",
    "MODES",
    "OBSERVABLES",
    "STEPS",
    "Checkpointing",
    "Distribution",
    "EnsembleResult",
    "Execution",
    "GibbsBands",
    "Grid",
    "GroundStates",
    "Model",
    "PublicBand",
    "Record",
    "Scene",
    "SceneError",
    "Snapshots",
    "__version__",
    "default_scene",
    "find_band",
    "ground_states",
    "model",
    "open_result",
    "partition_function",
    "run",
    "sample_bands",
    "scene_of",
    "simulate",
    "time_grid",
    "use_cpu_cores",
    "write_netcdf",
]
