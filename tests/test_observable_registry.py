"""Adding an observable is one entry in the registry (jaxshear.dynamics.observables): a toy
observable that carries state across steps (the last bands) and has a dimension of its own
(the lag) runs through simulate, the runner, checkpoint/resume and the netCDF file, and
its values equal a plain NumPy computation from the bands of the one-sample step."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import StopAfter

import jaxshear
from jaxshear import dynamics
from jaxshear.core import rng
from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics import Model, observables
from jaxshear.dynamics.observables import Carry, Dim, Observable
from jaxshear.ensemble import memory
from jaxshear.runs.runner import Checkpointing

LAGS = (1, 2, 3)

# --- the toy observable: the whole of what adding it takes -----------------------------
HISTORY = Carry(
    "band_history",
    init=lambda model, levels: {
        "history": jnp.full((len(LAGS), model.lattice.length), -1, jnp.int32)
    },
    update=lambda step: {
        "history": jnp.concatenate([step.band.j[None], step.carry["history"][:-1]])
    },
)
OVERLAP = Observable(
    "lag_overlap",
    "columns where the shear band is where it was lag steps before",
    "1",
    "none (a test of the registry)",
    record="lag_overlap",
    compute=lambda step: jnp.sum(step.band.j[None] == step.carry["history"], axis=1),
    value=observables.per_step,
    carries=(HISTORY,),
    dims=(Dim("lag", LAGS, "steps between the two bands"),),
    bound=lambda model: model.lattice.length,
)

SCENE = """\
name = "overlap"
lattice = "square"
disorder = "site"
sizes = [6]
samples = 3
seed = 11
steps = 10
observables = ["lag_overlap", "hamming_distance"]
"""


@pytest.fixture(scope="module")
def registered():
    with observables.registered(OVERLAP):
        yield


@functools.cache
def bands_of(length, seed, sample, steps):
    """The bands (steps + 1, L) that the one-sample step finds for one sample (the band at
    t = steps is measured without a refresh), with the default observables only."""
    model = Model(Lattice("square", "site", length, length), Arithmetic())
    key = rng.sample_key(seed, sample)

    def scan(state, t):
        band = dynamics.find(model, state)[0].j
        return dynamics.step(model, state, key, t)[0], band

    with jax.enable_x64(True):
        state = dynamics.initial_state(model, seed, sample)
        state, bands = jax.jit(lambda st: jax.lax.scan(scan, st, jnp.arange(steps)))(state)
        last = dynamics.find(model, state)[0].j
    return np.concatenate([np.asarray(bands), np.asarray(last)[None]])


def numpy_overlaps(length, seed, sample, steps):
    """Overlaps (steps + 1, lags) of the bands, counted in NumPy."""
    bands = bands_of(length, seed, sample, steps)
    out = np.zeros((steps + 1, len(LAGS)), np.int64)
    for t, band in enumerate(bands):
        for i, lag in enumerate(LAGS):
            if t - lag >= 0:
                out[t, i] = np.sum(band == bands[t - lag])
    return out


# the scene's model, record and execution (one set of compiled kernels for every test)
EXECUTION = {"execution": jaxshear.Execution(chunk=4)}


def test_a_toy_observable_runs_through_simulate(registered):
    scene = jaxshear.Scene.from_toml_string(SCENE)
    r = jaxshear.simulate(
        scene.model(6), samples=3, steps=10, seed=11, execution=jaxshear.Execution(chunk=4)
    )
    assert r.values["lag_overlap"].shape == (3, 11, len(LAGS))
    for s in range(3):
        want = numpy_overlaps(6, 11, s, 10)
        np.testing.assert_array_equal(r.values["lag_overlap"][s], want)
        np.testing.assert_array_equal(r.window["lag_overlap"][s], want)  # windows of 1 step
    np.testing.assert_array_equal(r.mean("lag_overlap"), r.values["lag_overlap"].mean(0))


def test_a_toy_carry_needs_no_memory_formula():
    """A model may hold an observable that is not registered; the memory estimate counts
    its carry's leaves from the shapes their init traces to."""
    model = Model(Lattice("square", "site", 6, 6), Arithmetic(), (OVERLAP,))
    assert model.names == ("lag_overlap",)
    assert model.carries == (HISTORY,)
    plain = Model(Lattice("square", "site", 6, 6), Arithmetic(), ())
    assert memory.carry_bytes(model) == {"band_history": 4 * len(LAGS) * 6}
    assert memory.state_bytes(model) == memory.state_bytes(plain) + 4 * len(LAGS) * 6


def test_a_toy_observable_runs_through_the_runner_and_the_file(registered, tmp_path):
    scene = jaxshear.Scene.from_toml_string(SCENE)
    out = tmp_path / "overlap.nc"
    ds = jaxshear.run(scene, output=out, **EXECUTION)
    back = jaxshear.open_result(out)
    for d in (ds, back):
        assert d["lag_overlap"].dims == ("size", "point", "lag")
        assert d["lag_overlap_per_sample"].dims == ("size", "sample", "point", "lag")
        np.testing.assert_array_equal(d["lag"].values, LAGS)
        assert d["lag"].attrs["long_name"] == "steps between the two bands"
        per = d["lag_overlap_per_sample"].sel(size=6).values
        for s in range(3):
            np.testing.assert_array_equal(per[s], numpy_overlaps(6, 11, s, 10))
        # the lag-1 overlap of sites is the number of columns the band kept
        ham = d["hamming_distance_per_sample"].sel(size=6).values[:, 1:]
        np.testing.assert_array_equal(per[:, 1:, 0], 6 - ham)
    assert scene.observables == ("hamming_distance", "lag_overlap")  # canonical order


def test_a_toy_observable_survives_checkpoint_and_resume(registered, tmp_path):
    scene = jaxshear.Scene.from_toml_string(SCENE)
    whole = jaxshear.run(scene, write=False, **EXECUTION)
    out = tmp_path / "overlap.nc"
    kw = {"output": out, "checkpoint": Checkpointing(1), **EXECUTION}
    partial = jaxshear.run(scene, stop=StopAfter(1), keep_state=True, **kw)
    assert partial.attrs["partial"] == 1
    assert _saved_arrays(tmp_path / "overlap.nc.ckpt") >= {"state.history", "rec.value.lag_overlap"}
    resumed = jaxshear.run(scene, resume=True, **kw)
    for var in whole.data_vars:
        np.testing.assert_array_equal(resumed[var].values, whole[var].values, err_msg=var)


def _saved_arrays(folder) -> set:
    """The names of the arrays of a checkpoint's batch files."""
    names = set()
    for path in folder.glob("N*-b*-g*.npz"):
        with np.load(path) as z:
            names |= set(z.files)
    return names


def test_registering_refuses_clashes_and_unregistering_forgets():
    clash = dataclasses.replace(OVERLAP, name="mean_density")
    with pytest.raises(ValueError, match="'mean_density' is already registered"):
        observables.register(clash)
    same_record = dataclasses.replace(OVERLAP, name="toy", record="band_sum")
    with pytest.raises(ValueError, match="record 'band_sum' is already registered"):
        observables.register(same_record)
    lost = dataclasses.replace(OVERLAP, name="toy", record="toy", carries=("nowhere",))
    with pytest.raises(TypeError, match="toy: carries must be Carry definitions"):
        observables.register(lost)
    other = dataclasses.replace(HISTORY, init=lambda model, levels: {})
    twin = dataclasses.replace(OVERLAP, name="toy", record="toy", carries=(other,))
    with pytest.raises(ValueError, match="two carries are named 'band_history'"):
        Model(Lattice("square", "site", 6, 6), Arithmetic(), (OVERLAP, twin))
    toy = dataclasses.replace(OVERLAP, name="toy", record="toy")
    with observables.registered(toy):
        assert "toy" in observables.names()
        assert jaxshear.Scene.from_toml_string(SCENE.replace("lag_overlap", "toy"))
    assert "toy" not in observables.names()
    with pytest.raises(ValueError, match="unknown observable 'toy'"):
        Model(Lattice("square", "site", 6, 6), Arithmetic(), ("toy",))
    with pytest.raises(ValueError, match=r"observables\[0\]"):
        jaxshear.Scene.from_toml_string(SCENE.replace("lag_overlap", "toy"))


def test_a_name_registered_again_gets_its_own_kernels():
    """Compiled kernels are cached per model: a model holds the definitions its names
    resolved to, so a name unregistered and registered again with another computation
    is computed anew (it returned the first definition's values before), with a warning
    that the name had another definition; a model made before keeps its own."""

    def toy(k):
        return Observable(
            "constant_toy",
            "a constant (a test of the kernel cache)",
            "1",
            "none (a test)",
            record="constant_toy",
            compute=lambda step: jnp.int64(k),
            value=observables.per_step,
        )

    def run():
        model = jaxshear.model("square", "site", length=6, width=6, observables=("constant_toy",))
        res = jaxshear.simulate(model, samples=1, steps=2, seed=1)
        return res.values["constant_toy"][0, 1:].tolist()

    with observables.registered(toy(1)):
        first = run()
        old = Model(Lattice("square", "site", 6, 6), Arithmetic(), ("constant_toy",))
    with pytest.warns(UserWarning, match="'constant_toy' was registered before with another"):
        observables.register(toy(7))
    try:
        second = run()
        new = Model(Lattice("square", "site", 6, 6), Arithmetic(), ("constant_toy",))
    finally:
        observables.unregister("constant_toy")
    assert first == [1.0, 1.0]
    assert second == [7.0, 7.0]
    assert old != new
    assert old.observables[0].compute is not new.observables[0].compute
    again = jaxshear.simulate(old, samples=1, steps=2, seed=1)
    assert again.values["constant_toy"][0, 1:].tolist() == [1.0, 1.0]
