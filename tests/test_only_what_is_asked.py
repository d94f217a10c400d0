"""A scene computes only what it asks for: contracts on the carry and the traced step."""

import functools

import jax
import jax.extend
import jax.numpy as jnp
import numpy as np
import pytest

import jaxshear
from jaxshear import dynamics
from jaxshear.arithmetic import Arithmetic
from jaxshear.dynamics import Model
from jaxshear.lattice import Lattice

LAT = Lattice("square", "bond", 13, 7)


def chunk_jaxpr(observables):
    model = Model(LAT, Arithmetic(), tuple(observables))
    with jax.enable_x64(True):
        state = jax.eval_shape(lambda: dynamics.initial_state(model, jnp.int64(0), 0))
        fn = functools.partial(dynamics.run_chunk, model, 16)
        jaxpr = jax.make_jaxpr(fn)(state, jnp.int64(0), 0, jnp.int64(0), jnp.int64(16))
    return state, jaxpr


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
    full_state, full = chunk_jaxpr(jaxshear.OBSERVABLES)
    band_state, band = chunk_jaxpr(["band_density"])
    # full: field, running total, previous band (rows and steps), one buffer per record
    assert [leaf.shape for leaf in jax.tree.leaves(full_state)] == [
        LAT.internal_shape,
        (),
        (LAT.length,),
        (LAT.length - 1,),
    ]
    assert [leaf.shape for leaf in jax.tree.leaves(band_state)] == [LAT.internal_shape]
    carry_full, carry_band = loop_carry(full), loop_carry(band)
    assert ((LAT.length,), "int32") in carry_full  # the previous band
    assert ((LAT.length,), "int32") not in carry_band
    assert ((), "int64") in carry_full  # running total (besides the loop counters)
    assert len(carry_band) == len(carry_full) - 3 - 2  # 3 leaves and 2 record buffers less
    assert len(full.out_avals) - len(band.out_avals) == 3 + 2
    assert count_eqns(band.jaxpr) < count_eqns(full.jaxpr)


def test_unrequested_observables_are_absent_from_the_output(tiny_scene):
    s = tiny_scene.replace(observables=("hamming_distance",), snapshots={})
    ds = jaxshear.run(s, write=False, progress=False)
    names = set(ds.data_vars)
    assert any(n.startswith("hamming_distance") for n in names)
    assert not any(n.startswith(("mean_density", "band_density", "snapshots")) for n in names)


@pytest.mark.parametrize("steps", [0, 5])
def test_zero_steps_runs_one_sweep_and_no_dynamics(steps):
    traced = []

    def listener(name, *_, **kwargs):
        if name == "/jax/core/compile/jaxpr_trace_duration":
            traced.append(kwargs.get("fun_name"))

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        # a size no other test uses, so that every kernel is traced afresh
        res = jaxshear.simulate("square", "site", 23 + 2 * steps, samples=2, steps=steps)
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert "_chunk" in traced if steps else "_chunk" not in traced
    assert "_measure" in traced
    np.testing.assert_array_equal(res.t, np.arange(steps + 1))
