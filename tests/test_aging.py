"""Two-time observables (issue: aging): the band overlap q(t_w, t) and its waiting times.
Its values against a plain NumPy reference are in test_dynamics.py (step by step, every
lattice and disorder); here: the waiting times of a scene, what is refused, q's window
averages and missing entries, invariance under batching, devices, split runs and
resume, and that a scene without it carries nothing for it."""

from pathlib import Path

import numpy as np
import pytest
from conftest import StopAfter, assert_same_dataset, assert_same_simulation

import jaxshear
from jaxshear import kernels
from jaxshear.runner import Checkpointing, RunError, merge, run
from jaxshear.scene import SceneError, default_waiting

ROOT = Path(__file__).resolve().parent.parent
SCENE = """\
name = "ag"
sizes = [8, 12]
samples = [3, 2]
seed = 3
steps = 200
observables = ["band_overlap", "hamming_distance"]

[grid]
linear_until = 4
points_per_decade = 6
"""


def scene(text=SCENE, **changes):
    return jaxshear.Scene.from_toml_string(text).replace(**changes)


def test_the_default_waiting_times_are_a_log_grid_to_a_tenth_of_the_shortest_run():
    assert default_waiting(1000.0) == (
        0.1,
        0.215443,
        0.464159,
        1.0,
        2.154435,
        4.641589,
        10.0,
        21.544347,
        46.415888,
        100.0,
    )
    assert default_waiting(0.5) == (0.1,)  # at least the first
    s = scene()  # t/N = 200/12 = 16.7 for the shorter run
    assert s.model(8).waiting_times == (1, 2, 4, 8)  # 0.1, 0.215, 0.464, 1.0 times 8
    assert s.model(12).waiting_times == (1, 3, 6, 12)
    given = scene(aging={"t_over_N": [0.5, 2.0]})
    assert given.model(8).waiting_times == (4, 16)
    assert scene(aging={"steps": [0, 5]}).model(12).waiting_times == (0, 5)
    plain = scene(observables=("hamming_distance",), aging={"steps": [0, 5]})
    assert plain.model(8).waiting_times == ()  # nothing reads them: the same model
    assert plain.model(8) == scene(observables=("hamming_distance",)).model(8)


@pytest.mark.parametrize(
    ("aging", "message"),
    [
        ({"steps": [5], "t_over_N": [1.0]}, "aging must give steps or t_over_N, not both"),
        ({"steps": [5, 5]}, "aging.steps must increase strictly, got [5, 5]"),
        ({"t_over_N": [2.0, 1.0]}, "aging.t_over_N must increase strictly"),
        ({"steps": [-1]}, "aging.steps[0] must be"),
        ({"steps": [201]}, "aging waiting times must lie within the run (size 8 runs 200 steps)"),
        ({"t_over_N": [0.1, 0.12]}, "aging.t_over_N must give distinct waiting times at size 8"),
        ({"every": 2}, "aging: unknown key 'every'"),
    ],
)
def test_bad_waiting_times_are_refused_in_one_line(aging, message):
    with pytest.raises(SceneError) as err:
        scene(aging=aging)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_overlap_is_one_at_its_waiting_time_missing_before_and_windows_only_after():
    s = scene(aging={"steps": [0, 3, 10]})  # on the grid
    ds = run(s, write=False, progress=False)
    for n in s.sizes:
        one = ds.sel(size=n)
        t = one["t"].values
        tw = one["waiting_time_steps"].values
        np.testing.assert_array_equal(tw, [0, 3, 10])
        q = one["band_overlap_per_sample"].values  # (sample, point, waiting_time)
        win = one["band_overlap_window_per_sample"].values
        for i, w in enumerate(tw):
            at = np.flatnonzero(t == w)[0]
            assert np.all(q[: s.samples[s.sizes.index(n)], at, i] == 1.0)
            assert np.isnan(q[:, t < w, i]).all()
            starts = np.concatenate([[0], t[:-1] + 1])
            ok = (starts >= w) & (t >= 0)
            real = slice(0, s.samples[s.sizes.index(n)])
            assert np.isfinite(win[real][:, ok, i]).all()
            assert np.isnan(win[:, starts < w, i]).all()
            assert np.all((q[real][:, t >= w, i] >= 0) & (q[real][:, t >= w, i] <= 1))


def test_invariant_under_batches_chunks_and_devices():
    kw = {
        "samples": 5,
        "steps": 90,
        "seed": 2,
        "observables": ("band_overlap",),
        "waiting_times": (0, 9, 30),
        "linear_until": 90,
    }
    ref = jaxshear.simulate("tilted", "bond", 8, **kw)
    for batch, chunk in [(1, 7), (2, 256), (5, 13)]:
        assert_same_simulation(
            ref, jaxshear.simulate("tilted", "bond", 8, batch_size=batch, chunk=chunk, **kw)
        )
    import jax

    two = jax.devices()[:2]
    assert_same_simulation(ref, jaxshear.simulate("tilted", "bond", 8, devices=two, **kw))


def test_split_runs_and_resume_give_the_whole(tmp_path):
    s = scene(aging={"steps": [0, 3, 20]}, observables=("band_overlap", "age_distribution"))
    whole = run(s, output=tmp_path / "whole.nc", progress=False, chunk=16)
    parts = []
    for a, b in [(0, 1), (1, 3)]:
        path = tmp_path / f"p{a}.nc"
        run(s, output=path, progress=False, samples=(a, b), chunk=16)
        parts.append(path)
    assert_same_dataset(merge(parts), whole, attrs=False)
    out = tmp_path / "resumed.nc"
    ck = Checkpointing(every_chunks=2, every_minutes=None)
    partial = run(s, output=out, progress=False, chunk=16, checkpoint=ck, stop=StopAfter(3))
    assert partial.attrs["partial"] == 1
    done = run(s, output=out, progress=False, chunk=16, checkpoint=ck, resume=True)
    assert_same_dataset(done, whole, attrs=False)


def test_extending_a_run_with_default_waiting_times_is_refused(tmp_path):
    out = tmp_path / "ag.nc"
    run(scene(), output=out, progress=False, keep_state=True)
    longer = scene(steps=400)  # the default waiting times follow the run's length
    assert longer.model(12).waiting_times != scene().model(12).waiting_times
    with pytest.raises(RunError, match=r"give \[aging\] t_over_N or steps to extend a run"):
        run(longer, output=out, progress=False, resume=True)
    fixed = {"t_over_N": [0.1, 1.0]}
    run(scene(aging=fixed), output=tmp_path / "f.nc", progress=False, keep_state=True)
    run(scene(steps=400, aging=fixed), output=tmp_path / "f.nc", progress=False, resume=True)


def test_a_scene_without_it_carries_nothing_for_it():
    from jaxshear import dynamics

    plain = jaxshear.model("square", "site", 10, observables=("hamming_distance",))
    with_it = jaxshear.model(
        "square", "site", 10, observables=("band_overlap",), waiting_times=(0, 4, 9)
    )
    import jax

    with jax.enable_x64(True):
        carry = jax.eval_shape(lambda: dynamics.initial_state(plain, 0, 0)).carry
        assert not {"tw_j", "tw_k", "last_refresh", "refresh_count"} & set(carry)
        carry = jax.eval_shape(lambda: dynamics.initial_state(with_it, 0, 0)).carry
        assert carry["tw_j"].shape == (3, 10)
    # in the compiled step: the (3 waiting times, L = 10) bands only where asked
    assert "3,10]" not in str(kernels.chunk_jaxpr(plain)).replace(" ", "")
    assert "3,10]" in str(kernels.chunk_jaxpr(with_it)).replace(" ", "")
    with pytest.raises(ValueError, match="band_overlap need waiting times"):
        jaxshear.model("square", "site", 8, observables=("band_overlap",))


@pytest.mark.parametrize(
    ("lattice", "disorder", "size"), [("square", "site", 8), ("hierarchical", "bond", 8)]
)
def test_persistence_falls_and_refresh_counts_grow(lattice, disorder, size):
    model = jaxshear.model(
        lattice,
        disorder,
        size,
        waiting_times=(0, 5, 20),
        observables=("persistence", "refresh_count"),
    )
    r = jaxshear.simulate(model, samples=3, steps=120, seed=4, linear_until=120)
    p, c = r.values["persistence"], r.values["refresh_count"]  # (sample, t, ...)
    for i, tw in enumerate((0, 5, 20)):
        assert np.all(p[:, tw, i] == 1.0)
        assert np.all(np.diff(p[:, tw:, i], axis=1) <= 0)  # non-increasing in t
    assert np.all(np.diff(c, axis=1) >= 0)  # non-decreasing in t
    assert np.all(np.diff(c, axis=2) <= 0)  # fewer cells refreshed at least 2k than k times
    lat = model.lattice
    assert np.all(c[:, 1, 0] == lat.band_cells / lat.n_cells)  # one band: its cells, once
    assert np.all(p[:, 1, 0] == 1 - lat.band_cells / lat.n_cells)


def test_the_age_distribution_sums_to_one_at_the_grid_points_only():
    model = jaxshear.model("tilted", "bond", 8, observables=("age_distribution",))
    r = jaxshear.simulate(model, samples=2, steps=300, seed=6, points_per_decade=4)
    h = r.values["age_distribution"]  # (sample, point, age bin)
    np.testing.assert_array_equal(h.sum(axis=2), 1.0)
    assert np.all(h[:, 0, 0] == 1.0)  # t = 0: every cell has age 1 (t + 1)
    assert np.isnan(r.window["age_distribution"]).all()  # no window averages
    # the oldest cells: a cell not refreshed by t has age t + 1, in bin floor(log2(t + 1))
    t = r.t
    top = np.floor(np.log2(t + 1)).astype(int)
    assert np.all(h[:, np.arange(t.size), top] > 0)
    assert np.all(h[:, np.arange(t.size), top + 1] == 0)


def test_the_two_time_panels_are_plotted_when_present(tmp_path, capsys):
    from jaxshear import cli

    out = tmp_path / "ag.nc"
    run(scene(), output=out, progress=False)
    assert cli.main(["plot", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert str(tmp_path / "ag-aging.png") in printed
    assert (tmp_path / "ag-aging.png").stat().st_size > 10_000
    plain = tmp_path / "plain.nc"
    run(scene(observables=("hamming_distance",)), output=plain, progress=False)
    assert cli.main(["plot", str(plain)]) == 0
    assert not (tmp_path / "plain-aging.png").exists()


def test_the_aging_experiment_runs_at_smoke_sizes(tmp_path):
    from conftest import python

    run_all = ROOT / "experiments" / "aging" / "run_all.py"
    proc = python(run_all, "--smoke", "--only", "aging_hierarchical", "--out", tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    ds = jaxshear.open_result(tmp_path / "aging_hierarchical.nc")
    assert ds.attrs["partial"] == 0
    assert {"band_overlap", "persistence", "age_distribution", "jump_rate"} <= set(ds)
    again = python(run_all, "--smoke", "--only", "aging_hierarchical", "--out", tmp_path)
    assert "done already" in again.stdout
