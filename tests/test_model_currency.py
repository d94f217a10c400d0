"""The model as the one currency: a scene's validated model per size runs as it is, in
the API and the runner, with the same results as the keyword form."""

import numpy as np
import pytest

import jaxshear


def test_a_scene_model_runs_in_simulate_as_the_keywords_do():
    scene = jaxshear.Scene(
        lattice="tilted", disorder="bond", sizes=[8], steps=30, objective="max", start_row=2
    )
    model = scene.model(8)
    a = jaxshear.simulate(model, samples=3, steps=30, seed=5)
    b = jaxshear.simulate(
        "tilted", "bond", 8, samples=3, steps=30, seed=5, objective="max", start_row=2
    )
    for name in model.observables:
        np.testing.assert_array_equal(a.values[name], b.values[name])
    with pytest.raises(
        TypeError,
        match=r"takes the model's parameters from the model: remove "
        r"arithmetic, start_row",
    ):
        jaxshear.simulate(model, samples=3, arithmetic="float32", start_row=3)
    with pytest.raises(jaxshear.SceneError, match=r"size must be one of the scene's sizes \[8\]"):
        scene.model(16)
