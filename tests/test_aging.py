"""Two-time observables (issue: aging): the band overlap q(t_w, t), the persistence, the
density correlation C(t_w, t) and their waiting times. Their values against a plain
NumPy reference are in test_dynamics.py (step by step, square and tilted lattices, site
and bond); here: the waiting times of a scene, what is refused, q's window averages and
missing entries, C against the snapshots (the hierarchical lattice too) and its exact
sums at the highest bit depth, invariance under batching, devices, split runs and resume,
the memory refusal, and that a scene without them carries nothing for them."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import StopAfter, assert_same_dataset, assert_same_simulation

import jaxshear
from jaxshear.dynamics import observables
from jaxshear.ensemble import kernels, memory
from jaxshear.files.tables import SceneError, default_waiting
from jaxshear.runs.merging import merge
from jaxshear.runs.runner import Checkpointing, RunError, run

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
    ds = run(s, write=False)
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
    model = jaxshear.model(
        "tilted", "bond", 8, observables=("band_overlap", "density_correlation"),
        waiting_times=(0, 9, 30),
    )  # fmt: skip
    kw = {"samples": 5, "steps": 90, "seed": 2, "record": jaxshear.Record(linear_until=90)}
    ref = jaxshear.simulate(model, **kw)
    for batch, chunk in [(1, 7), (2, 256), (5, 13)]:
        execution = jaxshear.Execution(batch_size=batch, chunk=chunk)
        assert_same_simulation(ref, jaxshear.simulate(model, execution=execution, **kw))
    import jax

    two = jaxshear.Execution(devices=jax.devices()[:2])
    assert_same_simulation(ref, jaxshear.simulate(model, execution=two, **kw))


@pytest.mark.extended  # tests/test_long_runs.py's split and resume, with the aging carries
def test_split_runs_and_resume_give_the_whole(tmp_path):
    s = scene(
        aging={"steps": [0, 3, 20]},
        observables=("band_overlap", "age_distribution", "density_correlation"),
    )
    whole = run(s, output=tmp_path / "whole.nc", execution=jaxshear.Execution(chunk=16))
    parts = []
    for a, b in [(0, 1), (1, 3)]:
        path = tmp_path / f"p{a}.nc"
        run(s, output=path, samples=(a, b), execution=jaxshear.Execution(chunk=16))
        parts.append(path)
    assert_same_dataset(merge(parts), whole, attrs=False)
    out = tmp_path / "resumed.nc"
    ck = Checkpointing(every_chunks=2, every_minutes=None)
    partial = run(
        s, output=out, checkpoint=ck, stop=StopAfter(3), execution=jaxshear.Execution(chunk=16)
    )
    assert partial.attrs["partial"] == 1
    done = run(s, output=out, checkpoint=ck, resume=True, execution=jaxshear.Execution(chunk=16))
    assert_same_dataset(done, whole, attrs=False)


def test_extending_a_run_with_default_waiting_times_is_refused(tmp_path):
    out = tmp_path / "ag.nc"
    run(scene(), output=out, keep_state=True)
    longer = scene(steps=400)  # the default waiting times follow the run's length
    assert longer.model(12).waiting_times != scene().model(12).waiting_times
    with pytest.raises(RunError, match=r"give \[aging\] t_over_N or steps to extend a run"):
        run(longer, output=out, resume=True)
    fixed = {"t_over_N": [0.1, 1.0]}
    run(scene(aging=fixed), output=tmp_path / "f.nc", keep_state=True)
    run(scene(steps=400, aging=fixed), output=tmp_path / "f.nc", resume=True)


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
    r = jaxshear.simulate(
        model, samples=3, steps=120, seed=4, record=jaxshear.Record(linear_until=120)
    )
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
    r = jaxshear.simulate(
        model, samples=2, steps=300, seed=6, record=jaxshear.Record(points_per_decade=4)
    )
    h = r.values["age_distribution"]  # (sample, point, age bin)
    np.testing.assert_array_equal(h.sum(axis=2), 1.0)
    assert np.all(h[:, 0, 0] == 1.0)  # t = 0: every cell has age 1 (t + 1)
    assert np.isnan(r.window["age_distribution"]).all()  # no window averages
    # the oldest cells: a cell not refreshed by t has age t + 1, in bin floor(log2(t + 1))
    t = r.t
    top = np.floor(np.log2(t + 1)).astype(int)
    assert np.all(h[:, np.arange(t.size), top] > 0)
    assert np.all(h[:, np.arange(t.size), top + 1] == 0)


@pytest.mark.extended  # 8 s; the figures of a result are checked by tests/test_cli.py
def test_the_two_time_panels_are_plotted_when_present(tmp_path, capsys):
    from jaxshear import cli

    out = tmp_path / "ag.nc"
    run(scene(), output=out)
    assert cli.main(["plot", str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert str(tmp_path / "ag-aging.png") in printed
    assert (tmp_path / "ag-aging.png").stat().st_size > 10_000
    dc = tmp_path / "dc.nc"
    run(scene(observables=("density_correlation",)), output=dc)
    assert cli.main(["plot", str(dc)]) == 0
    assert (tmp_path / "dc-aging.png").stat().st_size > 10_000
    plain = tmp_path / "plain.nc"
    run(scene(observables=("hamming_distance",)), output=plain)
    assert cli.main(["plot", str(plain)]) == 0
    assert not (tmp_path / "plain-aging.png").exists()


@pytest.mark.extended  # 13 s; the default pass runs the paper's and the temperature study's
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


def correlation(a, b) -> float:
    """C of two level arrays (the cells of the lattice), in Python integers."""
    a, b = a.astype(np.int64).astype(object), b.astype(np.int64).astype(object)
    n = a.size
    den = n * np.sum(a * a) - np.sum(a) ** 2
    return np.nan if den == 0 else (n * np.sum(a * b) - np.sum(a) * np.sum(b)) / den


@pytest.mark.parametrize(
    ("lattice", "disorder", "size", "arithmetic"),
    [("hierarchical", "bond", 8, "exact"), ("tilted", "site", 8, "float32")],
)
def test_density_correlation_is_that_of_the_snapshots(lattice, disorder, size, arithmetic):
    tws, steps, bits = (0, 5, 20), 40, 20
    model = jaxshear.model(
        lattice,
        disorder,
        size,
        arithmetic=arithmetic,
        bits=bits,
        observables=("density_correlation",),
        waiting_times=tws,
    )
    r = jaxshear.simulate(
        model,
        samples=2,
        steps=steps,
        seed=1,
        record=jaxshear.Record(linear_until=steps, snapshot_steps=range(41)),
    )
    c = r.values["density_correlation"]  # (sample, t, waiting time)
    valid = model.lattice.valid_mask()
    levels = np.floor(r.snapshots[:, :, valid] * 2.0**bits)  # (sample, t, cells)
    assert levels.shape[2] == model.lattice.n_cells
    for s in range(2):
        for i, tw in enumerate(tws):
            assert c[s, tw, i] == 1.0
            assert np.isnan(c[s, :tw, i]).all()
            want = [correlation(levels[s, tw], levels[s, t]) for t in range(tw, steps + 1)]
            np.testing.assert_array_equal(c[s, tw:, i], want)
    assert np.isnan(r.window["density_correlation"]).all()  # at the grid points only


@pytest.mark.parametrize("bits", [7, 24, 32])
def test_density_correlation_sums_exactly_at_high_bit_depths(bits):
    """Levels near 2**bits: a product of two is about 2**(2 bits), beyond int64 at 32 bits,
    and the sums over the cells further; the split levels give C exactly."""
    model = jaxshear.model(
        "square", "bond", 6, bits=bits, observables=("density_correlation",), waiting_times=(0, 3)
    )
    h, p = observables.level_split(model.max_level, model.lattice.n_cells)
    assert (h, p) == (-(-bits // 2), 2)
    assert observables.slot_dtype(model) == {7: np.uint8, 24: np.uint32, 32: np.int64}[bits]
    rng = np.random.default_rng(bits)
    field = 1 - rng.random(model.lattice.public_shape) * 2.0**-6  # levels above 2**bits (1 - 2**-6)
    r = jaxshear.simulate(
        model,
        steps=12,
        seed=3,
        initial_field=field,
        record=jaxshear.Record(linear_until=12, snapshot_steps=range(13)),
    )
    valid = model.lattice.valid_mask()
    levels = np.floor(r.snapshots[0][:, valid] * 2.0**bits)  # exact: bits + 1 <= 53
    assert levels[0].min() >= 2**bits - 2 ** (bits - 6)
    for i, tw in enumerate((0, 3)):
        want = [correlation(levels[tw], levels[t]) for t in range(tw, 13)]
        np.testing.assert_array_equal(r.values["density_correlation"][0, tw:, i], want)
        assert r.values["density_correlation"][0, tw, i] == 1.0


def test_density_correlation_combines_any_split_exactly():
    """The value from the moments of p parts of h bits against the direct Python-integer
    correlation: 45-bit levels (2 parts) and 57-bit levels (3 parts: 2 of 29 bits would
    overflow the sums of 50 cells; 50 cells of 57 bits are the most int64 level sums hold)."""
    rng = np.random.default_rng(0)
    for bits, parts in ((45, 2), (57, 3)):
        top = 2**bits - 1
        a = [int(v) for v in rng.integers(0, top, 50, dtype=np.int64)]
        b = [int(v) for v in rng.integers(0, top, 50, dtype=np.int64)]
        n = len(a)
        sab = sum(x * y for x, y in zip(a, b, strict=True))
        want = (n * sab - sum(a) * sum(b)) / (n * sum(x * x for x in a) - sum(a) ** 2)
        h, p = observables.level_split(top, n)
        assert p == parts
        assert n * (2**h - 1) ** 2 <= 2**63 - 1
        pa = [[(x >> (h * i)) & (2**h - 1) for x in a] for i in range(p)]
        pb = [[(y >> (h * i)) & (2**h - 1) for y in b] for i in range(p)]

        def dot(u, v):
            return sum(x * y for x, y in zip(u, v, strict=True))

        moments = [sum(a), sum(b)]
        moments += [dot(pa[i], pa[j]) for i in range(p) for j in range(i, p)]
        moments += [dot(pa[i], pb[j]) for i in range(p) for j in range(p)]
        assert max(moments) <= 2**63 - 1
        # what the value reads of its model: the cells and the top level (57 bits: no
        # model's laws reach it)
        scale = SimpleNamespace(lattice=SimpleNamespace(n_cells=n), max_level=top)
        assert observables.correlation_value(moments, 1, scale) == want
        assert np.isnan(observables.correlation_value(moments, 2, scale))  # no window value
        flat = [sum(a), sum(a), *[dot(pa[i], pa[j]) for i in range(p) for j in range(i, p)]]
        flat += [dot(pa[i], pa[j]) for i in range(p) for j in range(p)]
        assert observables.correlation_value(flat, 1, scale) == 1.0  # C(t_w, t_w)


def test_density_correlation_of_a_uniform_field_is_missing():
    r = jaxshear.simulate(
        jaxshear.model(
            "square", "site", 6, observables=("density_correlation",), waiting_times=(0,)
        ),
        steps=0,
        initial_field=np.full((6, 6), 0.3),
    )
    assert np.isnan(r.values["density_correlation"]).all()


def test_density_correlation_memory_is_counted_and_a_scene_beyond_it_refused(tmp_path, monkeypatch):
    from jaxshear.runs import runner

    model = jaxshear.model(
        "square", "site", 64, observables=("density_correlation",), waiting_times=(0, 5, 50)
    )
    per_sample = 3 * 64 * 64 * 4  # waiting times x cells x bytes per level (uint32)
    assert memory.state_bytes(model) - 64 * 64 * 4 == per_sample
    plain = jaxshear.model("square", "site", 64, observables=("band_density",))
    assert memory.state_bytes(plain) == 64 * 64 * 4
    many = scene(
        sizes=[256],
        samples=[1],
        steps=10_000,
        observables=("density_correlation",),
        aging={"steps": list(range(0, 2000, 20))},
    )
    compiled = []
    monkeypatch.setattr(runner._Run, "go", lambda self: compiled.append(1))
    note = (
        r"; density_correlation keeps a field of levels per waiting time: 100 waiting times x "
        r"65536 cells x 4 bytes per level = 26214400 bytes \(25\.0 MiB\) per sample; fewer "
        r"\[aging\] waiting times \(steps or t_over_N\) need less; use smaller sizes"
    )
    budget = 24 * 2**20
    with pytest.raises(
        RunError, match=r"size 256 needs about .* per sample, more than .*" + note
    ) as err:
        run(many, output=tmp_path / "many.nc", execution=jaxshear.Execution(memory_budget=budget))
    assert "\n" not in str(err.value)
    assert not compiled
    assert not list(tmp_path.iterdir())
    run(
        many.replace(aging={"steps": [0, 1000]}),
        output=tmp_path / "ok.nc",
        execution=jaxshear.Execution(memory_budget=budget),
    )
    assert compiled == [1]  # two waiting times fit
    with pytest.raises(ValueError, match=r"less than one sample needs .*" + note[:40]):
        jaxshear.simulate(
            many.model(256), steps=10, execution=jaxshear.Execution(memory_budget=budget)
        )
