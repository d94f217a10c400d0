"""The refresh rule as a seam: a refresh zone of width w (the band's site and the w sites on
either side of it in each column get fresh draws). Equality with the NumPy reference at
w = 1, 2 is in tests/test_dynamics.py; here the draws' independence of batch, chunk,
resume and width, the monotone mean density at w = 0 only, and the scene key."""

import numpy as np
import pytest
from conftest import StopAfter, assert_same_simulation

import jaxshear
from jaxshear.files.tables import SceneError
from jaxshear.runs.runner import Checkpointing

SCENE = """\
name = "zone"
lattice = "square"
sizes = [8]
samples = 3
seed = 4
steps = 24
refresh_width = 1
observables = ["mean_density", "persistence", "refresh_count"]
[aging]
steps = [0, 5]
"""


def zone_run(width, **kw):
    model = jaxshear.model("square", "site", 8, refresh_width=width)
    return jaxshear.simulate(
        model,
        samples=kw.pop("samples", 4),
        steps=kw.pop("steps", 40),
        seed=2,
        record=jaxshear.Record(final=True, linear_until=40),
        **kw,
    )


def test_a_zone_gives_the_same_bits_for_any_batch_and_chunk():
    whole = zone_run(1)
    for batch, chunk in ((1, 7), (3, 64)):
        again = zone_run(1, execution=jaxshear.Execution(batch_size=batch, chunk=chunk))
        assert_same_simulation(whole, again)


def test_a_wider_zone_draws_the_narrower_ones_levels():
    """After one step (one band, found on the same initial field) the zone of width 2
    holds the width-1 zone's levels where that one refreshed, and differs from it only
    at the rows +-2 from the band."""
    w1, w2 = zone_run(1, steps=1), zone_run(2, steps=1)
    w0 = zone_run(0, steps=1)
    first = jaxshear.simulate(
        jaxshear.model("square", "site", 8), samples=4, steps=0, seed=2,
        record=jaxshear.Record(final=True),
    ).final_levels  # fmt: skip
    for s in range(4):
        band0 = first[s] != w0.final_levels[s]  # where the band was refreshed (a.s.)
        rows = np.argmax(band0, axis=1)  # the band's row per column
        assert band0.sum() == 8
        y = np.arange(8)[None, :]
        off = (y - rows[:, None] + 4) % 8 - 4  # row offset from the band, in -4..3
        np.testing.assert_array_equal(
            w1.final_levels[s][abs(off) <= 1], w2.final_levels[s][abs(off) <= 1]
        )
        np.testing.assert_array_equal(w0.final_levels[s][off == 0], w1.final_levels[s][off == 0])
        np.testing.assert_array_equal(first[s][abs(off) > 1], w1.final_levels[s][abs(off) > 1])
        np.testing.assert_array_equal(first[s][abs(off) > 2], w2.final_levels[s][abs(off) > 2])
    assert np.all(w1.values["mean_density"][:, 0] == w0.values["mean_density"][:, 0])


def test_the_mean_density_is_monotone_at_width_0_only():
    """Exact mode: at w = 0 every refresh replaces the band's cells, the lowest path, so
    the mean density off the band never falls; a zone also refreshes cells off the band,
    which can fall (this seed shows it)."""
    for width, monotone in ((0, True), (2, False)):
        r = zone_run(width, samples=8, steps=200)
        rho = r.values["mean_density"]
        assert bool(np.all(np.diff(rho, axis=1) >= 0)) is monotone, width


def test_a_zone_survives_checkpoint_and_resume(tmp_path):
    scene = jaxshear.Scene.from_toml_string(SCENE)
    whole = jaxshear.run(scene, write=False, execution=jaxshear.Execution(chunk=4))
    out = tmp_path / "zone.nc"
    kw = {"output": out, "checkpoint": Checkpointing(1), "execution": jaxshear.Execution(chunk=4)}
    partial = jaxshear.run(scene, stop=StopAfter(1), keep_state=True, **kw)
    assert partial.attrs["partial"] == 1
    resumed = jaxshear.run(scene, resume=True, **kw)
    for var in whole.data_vars:
        np.testing.assert_array_equal(resumed[var].values, whole[var].values, err_msg=var)
    back = jaxshear.open_result(out)
    assert jaxshear.scene_of(back).refresh_width == 1
    assert "refresh zone of 1 sites" in back.attrs["summary"]
    # at t = 1 the refreshed fraction is (2w + 1) / N exactly
    np.testing.assert_array_equal(back["refresh_count"].sel(size=8).values[1, 0], 3 / 8)


def test_the_scene_key_is_checked_and_left_out_at_its_default():
    base = jaxshear.Scene.from_toml_string(SCENE)
    assert base.refresh_width == 1
    assert "refresh_width = 1" in base.to_toml()
    plain = base.replace(refresh_width=0)
    assert "refresh_width" not in plain.to_toml()
    for bad, rule in (
        ("-1", r"refresh_width must be an integer >= 0, got -1 \(at size 8\)"),
        ("1.5", r"refresh_width must be an integer >= 0, got 1.5"),
        ("4", r"refresh_width = 4: the zone's 2w \+ 1 sites must be distinct .* at most 3"),
    ):
        with pytest.raises(SceneError, match=rule):
            jaxshear.Scene.from_toml_string(
                SCENE.replace("refresh_width = 1", f"refresh_width = {bad}")
            )
    bond = SCENE.replace('lattice = "square"', 'lattice = "square"\ndisorder = "bond"')
    with pytest.raises(SceneError, match="defined for site disorder only"):
        jaxshear.Scene.from_toml_string(bond)
    with pytest.raises(ValueError, match="not defined on the hierarchical lattice"):
        jaxshear.model("hierarchical", "bond", 8, refresh_width=1)
