"""A scene computes only what it asks for: contracts on the carry and the traced step."""

import jax
import jax.extend
import numpy as np
import pytest

import jaxshear
from jaxshear import dynamics
from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.lattice import Lattice
from jaxshear.dynamics import Model
from jaxshear.ensemble import simulation as ensemble

LAT = Lattice("square", "bond", 13, 7)


def chunk_jaxpr(observables):
    model = Model(LAT, Arithmetic(), tuple(observables))
    with jax.enable_x64(True):
        state = jax.eval_shape(lambda: dynamics.initial_state(model, 0, 0))
    return state, ensemble.chunk_jaxpr(model, samples=2, chunk=16)


def loop_carry(jaxpr):
    (loop,) = [e for e in jaxpr.jaxpr.eqns if e.primitive.name == "while"]
    return [(tuple(v.aval.shape), str(v.aval.dtype)) for v in loop.outvars]


def count_eqns(jaxpr):
    total = 0
    for eqn in jaxpr.eqns:
        total += 1
        for sub in jax.extend.core.jaxprs_in_params(eqn.params):
            total += count_eqns(sub)
    return total


def test_carry_holds_only_what_the_observables_need():
    full_state, full = chunk_jaxpr(jaxshear.DEFAULT_OBSERVABLES)
    band_state, band = chunk_jaxpr(["band_density"])
    # full: field, running total, previous band (rows and steps), one buffer per record
    assert full_state.field.shape == LAT.internal_shape
    assert {k: v.shape for k, v in full_state.carry.items()} == {
        "total": (),
        "prev_j": (LAT.length,),
        "prev_k": (LAT.length - 1,),
    }
    assert len(jax.tree.leaves(full_state)) == 4
    assert [leaf.shape for leaf in jax.tree.leaves(band_state)] == [LAT.internal_shape]
    carry_full, carry_band = loop_carry(full), loop_carry(band)  # a batch of 2 samples
    assert ((2, LAT.length), "int32") in carry_full  # the previous band's rows
    assert ((2, LAT.length - 1), "int8") in carry_full  # and its steps
    assert ((2,), "int64") in carry_full  # the running total
    assert ((2, LAT.length), "int32") not in carry_band
    assert ((2, LAT.length - 1), "int8") not in carry_band
    assert ((2,), "int64") not in carry_band
    buffers = [c for c in carry_full if c == ((2, 16), "int64")]
    assert len(buffers) == 3  # one record buffer per observable
    assert [c for c in carry_band if c == ((2, 16), "int64")] == [((2, 16), "int64")]
    assert len(carry_band) == len(carry_full) - 3 - 2  # 3 state leaves and 2 buffers less
    assert count_eqns(band.jaxpr) < count_eqns(full.jaxpr)


def test_unrequested_observables_are_absent_from_the_output(tiny_scene):
    s = tiny_scene.replace(observables=("hamming_distance",), snapshots={})
    ds = jaxshear.run(s, write=False)
    names = set(ds.data_vars)
    assert any(n.startswith("hamming_distance") for n in names)
    assert not any(n.startswith(("mean_density", "band_density", "snapshots")) for n in names)


@pytest.mark.parametrize("steps", [0, 5])
def test_zero_steps_runs_one_sweep_and_no_dynamics(steps):
    compiles = []

    def listener(name, *_, **__):
        if name == "/jax/core/compile/backend_compile_duration":
            compiles.append(name)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        # a size no other test uses, so that every kernel compiles afresh
        res = jaxshear.simulate(
            jaxshear.model("square", "site", 23 + 2 * steps), samples=2, steps=steps
        )
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    # the initial state and the measurement; the chunk of dynamics only if there are steps
    assert len(compiles) == (3 if steps else 2)
    assert res.info["chunk_calls"] == (1 if steps else 0)
    np.testing.assert_array_equal(res.t, np.arange(steps + 1))


def test_density_correlation_carries_its_levels_only_where_asked():
    """The levels per waiting time (a (waiting times, *internal) field per sample) are in
    the carry and the traced chunk of a model that asks for density_correlation only."""
    waiting = (0, 3, 9)
    plain = Model(LAT, Arithmetic(), ("band_overlap",), waiting_times=waiting)
    asked = Model(LAT, Arithmetic(), ("band_overlap", "density_correlation"), waiting_times=waiting)
    shape = (2, len(waiting), *LAT.internal_shape)  # a batch of 2 samples
    with jax.enable_x64(True):
        carry = jax.eval_shape(lambda: dynamics.initial_state(plain, 0, 0)).carry
        assert "tw_levels" not in carry
        carry = jax.eval_shape(lambda: dynamics.initial_state(asked, 0, 0)).carry
        assert carry["tw_levels"].shape == shape[1:]
    assert (shape, "uint32") not in loop_carry(ensemble.chunk_jaxpr(plain, samples=2, chunk=16))
    assert (shape, "uint32") in loop_carry(ensemble.chunk_jaxpr(asked, samples=2, chunk=16))
    text = str(ensemble.chunk_jaxpr(plain, samples=2, chunk=16)).replace(" ", "")
    assert "uint32[2,3," not in text
