"""The model as the one currency: a scene's validated model per size runs as it is, in
the API and the runner, with the same results as the keyword form."""

import numpy as np
import pytest
from conftest import assert_same_simulation

import jaxshear


def test_a_scene_model_runs_in_simulate_as_jaxshear_model_s_does():
    scene = jaxshear.Scene(
        lattice="tilted", disorder="bond", sizes=[8], steps=30, objective="max", start_row=2
    )
    model = scene.model(8)
    a = jaxshear.simulate(model, samples=3, steps=30, seed=5)
    b = jaxshear.simulate(
        jaxshear.model("tilted", "bond", 8, objective="max", start_row=2),
        samples=3,
        steps=30,
        seed=5,
    )
    for name in model.names:
        np.testing.assert_array_equal(a.values[name], b.values[name])
    with pytest.raises(jaxshear.SceneError, match=r"size must be one of the scene's sizes \[8\]"):
        scene.model(16)


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda: jaxshear.Execution(batch_size=0), ValueError, r"^batch_size must be >= 1, got 0$"),
        (lambda: jaxshear.Execution(chunk="8"), TypeError, r"^chunk must be an integer, got '8'$"),
        (lambda: jaxshear.Execution(devices=()), ValueError, r"^devices must hold at least one"),
        (
            lambda: jaxshear.Execution(memory_budget=0),
            ValueError,
            r"^memory_budget must be a positive number of bytes, got 0$",
        ),
        (
            lambda: jaxshear.Execution(progress=3),
            TypeError,
            r"^progress must be True, False, None or a callable, got 3$",
        ),
        (
            lambda: jaxshear.Checkpointing(every_chunks=0),
            ValueError,
            r"^every_chunks must be >= 1, got 0$",
        ),
        (lambda: jaxshear.Record(linear_until=-1), ValueError, r"^linear_until must be >= 0"),
        (lambda: jaxshear.Record(points_per_decade=0), ValueError, r"^points_per_decade must be"),
        (
            lambda: jaxshear.Record(snapshot_steps=[1.5]),
            TypeError,
            r"^snapshot_steps must hold integers, got \[1.5\]$",
        ),
        (lambda: jaxshear.Record(final="yes"), TypeError, r"^final must be True or False"),
    ],
)
def test_record_and_execution_refuse_bad_fields_when_made(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_simulate_takes_a_model_a_record_and_an_execution():
    model = jaxshear.model("square", "bond", 8, arithmetic="float32")
    record = jaxshear.Record(
        linear_until=4, snapshot_steps=[0, 6], snapshot_samples=[1], final=True
    )
    calls = []
    execution = jaxshear.Execution(
        batch_size=2, chunk=3, progress=lambda done, total: calls.append((done, total))
    )
    a = jaxshear.simulate(model, samples=3, steps=12, seed=7, record=record, execution=execution)
    b = jaxshear.simulate(
        jaxshear.model("square", "bond", 8, arithmetic="float32"),
        samples=3,
        steps=12,
        seed=7,
        record=jaxshear.Record(
            linear_until=4, snapshot_steps=[0, 6], snapshot_samples=[1], final=True
        ),
    )
    assert_same_simulation(a, b)
    # (steps done, steps in all) after every chunk: two batches of 12 steps, chunks of 3
    assert calls == [(3 * i, 2 * 12) for i in range(1, 9)]
    with pytest.raises(ValueError, match=r"progress=True asks for a bar, which jaxshear.run draws"):
        jaxshear.simulate(model, samples=1, execution=jaxshear.Execution(progress=True))
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'linear_until'"):
        jaxshear.simulate(model, record=record, linear_until=3)  # the Record's field
    with pytest.raises(TypeError, match=r"^simulate takes a Model \(jaxshear.model"):
        jaxshear.simulate("square", samples=3)
    with pytest.raises(TypeError, match=r"^record must be a jaxshear Record, got"):
        jaxshear.simulate(model, record={"final": True})
    g = jaxshear.ground_states(model, samples=3, seed=7, execution=execution)
    h = jaxshear.ground_states("square", "bond", 8, arithmetic="float32", samples=3, seed=7)
    np.testing.assert_array_equal(g.energy, h.energy)
    np.testing.assert_array_equal(g.displacement, h.displacement)


def test_a_memory_budget_cuts_the_batch_and_refuses_what_cannot_fit():
    from jaxshear.ensemble import memory
    from jaxshear.ensemble.hostloop import Ensemble

    model = jaxshear.model("square", "site", 16)
    budget = memory.device_bytes(model, 3, 256)
    ens = Ensemble(model, samples=10, execution=jaxshear.Execution(memory_budget=budget))
    assert ens.batch <= 3
    assert Ensemble(model, samples=10).batch == 10
    with pytest.raises(ValueError, match=r"^memory_budget 1000 bytes is less than one sample"):
        Ensemble(model, samples=10, execution=jaxshear.Execution(memory_budget=1000))
