"""Long runs that survive: checkpoint and resume bit-for-bit, extension, refusals, locks,
split runs and merge, memory budgets, and injected disk faults."""

import errno
import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import StopAfter, jaxshear_process
from conftest import assert_same_dataset as assert_same_result

import jaxshear
from jaxshear.files import checkpoint
from jaxshear.files.checkpoint import CheckpointError, Store, output_lock
from jaxshear.runs.merging import merge
from jaxshear.runs.runner import Checkpointing, RunError, plan, run

SCENE = """\
name = "long"
lattice = "square"
disorder = "bond"
sizes = [8, 12]
samples = [5, 3]
seed = 11
steps = 300

[grid]
linear_until = 4
points_per_decade = 6

[snapshots]
steps = [40, 250]
samples = [1, 2]
"""


def scene(**changes):
    return jaxshear.Scene.from_toml_string(SCENE).replace(**changes)


KW = {"execution": jaxshear.Execution(batch_size=2, chunk=32)}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "long.nc"
    return run(scene(), output=path, **KW)


@pytest.mark.parametrize("stop_after", [1, 9, 23])
def test_stop_and_resume_is_bitwise_equal(tmp_path, reference, stop_after):
    out = tmp_path / "long.nc"
    ck = Checkpointing(every_chunks=3, every_minutes=None)
    part = run(scene(), output=out, checkpoint=ck, stop=StopAfter(stop_after), **KW)
    assert part.attrs["partial"] == 1
    on_disk = jaxshear.open_result(out)  # the partial result is readable
    assert on_disk.attrs["partial"] == 1
    assert on_disk.attrs["step_reached"] == part.attrs["step_reached"]
    done = run(scene(), output=out, checkpoint=ck, resume=True, **KW)
    assert done.attrs["partial"] == 0
    assert_same_result(done, reference)
    assert_same_result(jaxshear.open_result(out), reference)


def test_a_finished_run_extends_to_a_longer_scene(tmp_path):
    out = tmp_path / "long.nc"
    ck = Checkpointing(every_chunks=4, every_minutes=None)
    run(scene(steps=263), output=out, checkpoint=ck, keep_state=True, **KW)
    extended = run(scene(), output=out, checkpoint=ck, resume=True, **KW)
    assert not out.with_name(out.name + ".ckpt").exists()  # extended without keep_state
    whole = run(scene(), output=tmp_path / "whole.nc", **KW)
    assert_same_result(extended, whole)


def test_partial_results_have_statistics_over_the_samples_recorded(tmp_path):
    out = tmp_path / "long.nc"
    ds = run(
        scene(),
        output=out,
        stop=StopAfter(12),
        checkpoint=Checkpointing(every_chunks=1, every_minutes=None),
        **KW,
    )
    # size 8 runs in batches of samples (0, 1), (2, 3), (4,), each in 11 chunks (32 steps,
    # split at the snapshots 40 and 250): the 13th poll stops it with the first batch done,
    # the second at step 40, the third and size 12 not started
    assert ds.attrs["partial"] == 1
    assert ds.attrs["step_reached"] == 40
    assert list(ds["size"].values) == [8]
    per = ds["band_density_per_sample"].sel(size=8)
    counts = per.notnull().sum("sample")
    assert counts.max() == 4
    assert counts.min() == 2
    assert per.sel(sample=4).isnull().all()
    k = int(np.flatnonzero(counts.values == 4)[-1])  # the last point all 4 recorded
    np.testing.assert_allclose(
        ds["band_density"].sel(size=8).isel(point=k), per.isel(point=k).mean("sample"), rtol=1e-15
    )


def refused(tmp_path, **kw):
    out = tmp_path / "long.nc"
    run(
        scene(),
        output=out,
        stop=StopAfter(5),
        checkpoint=Checkpointing(every_chunks=2, every_minutes=None),
        **KW,
    )
    return out


def test_resume_refuses_another_scene(tmp_path):
    out = refused(tmp_path)
    with pytest.raises(RunError, match=r"differs in seed; only the length"):
        run(scene(seed=12), output=out, resume=True, **KW)
    with pytest.raises(RunError, match=r"differs in observables, snapshots"):
        run(scene(observables=("band_density",), snapshots={}), output=out, resume=True, **KW)
    with pytest.raises(RunError, match=r"covers samples None, this run asks for \[0, 2\]"):
        run(scene(), output=out, resume=True, samples=(0, 2), **KW)


def test_resume_refuses_a_shorter_scene_than_run(tmp_path):
    out = tmp_path / "long.nc"
    run(
        scene(steps=280),
        output=out,
        checkpoint=Checkpointing(every_minutes=None),
        keep_state=True,
        **KW,
    )
    with pytest.raises(RunError, match=r"to step 280, beyond this scene's 260 steps"):
        run(scene(steps=260), output=out, resume=True, **KW)


def test_resume_refuses_another_state_format(tmp_path, monkeypatch):
    out = refused(tmp_path)
    monkeypatch.setattr(checkpoint, "FORMAT", checkpoint.FORMAT + 1)
    with pytest.raises(RunError, match=r"has state format 1 .*reads format 2 only"):
        run(scene(), output=out, resume=True, **KW)


@pytest.mark.parametrize("damage", ["flip", "truncate"])
def test_resume_refuses_a_corrupted_or_truncated_checkpoint(tmp_path, damage):
    out = refused(tmp_path)
    folder = out.with_name(out.name + ".ckpt")
    batch = sorted(folder.glob("N*.npz"))[0]
    data = bytearray(batch.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0xFF
    else:
        data = data[: len(data) // 3]
    batch.write_bytes(bytes(data))
    with pytest.raises(RunError, match=r"is corrupted or truncated \(checksum mismatch\)"):
        run(scene(), output=out, resume=True, **KW)


def test_resume_refuses_a_corrupted_manifest_and_a_missing_checkpoint(tmp_path):
    out = refused(tmp_path)
    manifest = out.with_name(out.name + ".ckpt") / "manifest.json"
    text = json.loads(manifest.read_text())
    text["batches"]["8/0"]["t"] += 1
    manifest.write_text(json.dumps(text))
    with pytest.raises(RunError, match=r"manifest .* is corrupted \(checksum mismatch\)"):
        run(scene(), output=out, resume=True, **KW)
    with pytest.raises(RunError, match=r"no checkpoint to resume"):
        run(scene(), output=tmp_path / "other.nc", resume=True, **KW)


def test_a_fresh_run_does_not_overwrite_a_checkpoint(tmp_path):
    out = refused(tmp_path)
    with pytest.raises(
        RunError, match=r"a checkpoint of this scene is kept at .*--resume, or --force"
    ):
        run(scene(), output=out, checkpoint=Checkpointing(), **KW)


def test_a_second_writer_is_refused_and_a_killed_holder_releases(tmp_path):
    out = tmp_path / "long.nc"
    with output_lock(out), pytest.raises(CheckpointError, match=r"another jaxshear run"):
        run(scene(steps=5, snapshots={}), output=out, **KW)
    # a process that holds the lock and is killed releases it
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from jaxshear.files.checkpoint import output_lock\n"
            f"with output_lock({str(out)!r}):\n    print('held', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(CheckpointError, match=rf"pid {holder.pid}\) is writing"):
        run(scene(steps=5, snapshots={}), output=out, **KW)
    holder.kill()
    holder.communicate()
    run(scene(steps=5, snapshots={}), output=out, **KW)


def test_split_runs_merge_into_the_whole(tmp_path, reference):
    parts = []
    for a, b in [(0, 2), (2, 4), (4, 9)]:
        path = tmp_path / f"part{a}.nc"
        run(scene(), output=path, samples=(a, b), **KW)
        parts.append(path)
    merged = merge(parts[::-1], output=tmp_path / "merged.nc")
    assert_same_result(merged, reference, attrs=False)
    with pytest.raises(RunError, match=r"not each of 0..4 exactly once"):
        merge(parts[:2])


def test_parts_split_by_size_merge_into_the_whole(tmp_path, reference, capsys):
    """Parts that are scenes of one size each (one of them split by samples too), as a job
    array by size would make them, joined by the command line, with and without --scene."""
    from jaxshear import cli
    from jaxshear.dask.parts import part_scene

    whole = scene()
    parts = []
    for n, count in zip(whole.sizes, whole.samples, strict=True):
        one = part_scene(whole, n).replace(name=f"long{n}")
        ranges = [(0, 2), (2, count)] if n == 8 else [(0, count)]
        for a, b in ranges:
            path = tmp_path / f"N{n}.{a}.nc"
            run(one, output=path, samples=(a, b), **KW)
            parts.append(str(path))
    (tmp_path / "long.toml").write_text(SCENE)
    out = tmp_path / "merged.nc"
    toml = str(tmp_path / "long.toml")
    assert cli.main(["merge", *parts[::-1], "-o", str(out), "--scene", toml]) == 0
    merged = jaxshear.open_result(out)
    assert_same_result(merged, reference, attrs=False)
    assert jaxshear.scene_of(merged) == whole
    assert merged.attrs["merged_from"] == 3
    assert "sample_range" not in merged.attrs  # rebuilt, not the first part's attributes
    # without --scene: the scene of all the sizes (named after the first part)
    assert jaxshear.scene_of(merge(parts)) == whole.replace(name="long8")
    capsys.readouterr()
    other = tmp_path / "other.nc"
    run(part_scene(whole, 12).replace(seed=12), output=other, **KW)
    assert cli.main(["merge", parts[0], parts[1], str(other), "-o", str(tmp_path / "x.nc")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"jaxshear: error: {other} was made by another scene than {parts[0]} (it differs in seed)"
    )
    with pytest.raises(RunError, match=r"holds size 12, which the scene has not \(\[8\]\)"):
        merge(parts, scene=part_scene(whole, 8))
    with pytest.raises(RunError, match=r"the parts hold no sample of size 12"):
        merge(parts[:2], scene=whole)


def test_memory_budget_sizes_batches_and_refuses_what_cannot_fit():
    s = scene(samples=[16, 12])
    p = plan(s, memory_budget=2**40)
    assert [q["batch"] for q in p] == [16, 12]  # the cache rule, when memory is ample
    host = max(q["host_bytes"] for q in p)
    per = max(q["bytes_per_sample"] for q in p)
    budget = host + 5.5 * per
    small = plan(s, memory_budget=budget)
    assert 1 < small[1]["batch"] < 12, small  # size 12 no longer fits in one batch
    assert all(q["host_bytes"] + q["bytes_per_batch"] <= budget for q in small)
    with pytest.raises(
        RunError,
        match=r"size 12 needs about .* of memory per sample, more than the .* left of the "
        r"memory budget",
    ):
        plan(s, memory_budget=host + per / 2)
    with pytest.raises(
        RunError,
        match=r"size 8 needs about .* of host memory \(16 samples x 17 grid points, "
        r"2 snapshots of 2 samples\), more than the memory budget of",
    ):
        plan(s, memory_budget=host / 2)


@pytest.mark.parametrize(("where", "code"), [("checkpoint", errno.ENOSPC), ("netcdf", errno.EROFS)])
def test_disk_faults_lose_nothing(tmp_path, monkeypatch, reference, where, code):
    """A full disk or a read-only folder fails the write; the previous checkpoint and
    output stay valid and a later resume completes the run exactly."""
    out = tmp_path / "long.nc"
    ck = Checkpointing(every_chunks=2, every_minutes=None)
    run(scene(), output=out, checkpoint=ck, stop=StopAfter(6), **KW)
    before = {p.name: p.read_bytes() for p in out.parent.rglob("*") if p.is_file()}
    real_replace = os.replace

    def failing_replace(src, dst):
        if (where == "checkpoint") == str(dst).endswith((".npz", ".json")):
            raise OSError(code, os.strerror(code), str(dst))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match=os.strerror(code)) as exc:
        run(scene(), output=out, checkpoint=ck, resume=True, **KW)
    assert exc.value.errno == code
    after = {p.name: p.read_bytes() for p in out.parent.rglob("*") if p.is_file()}
    assert not [n for n in after if n.endswith(".tmp")]  # no temporary file left behind
    assert after["long.nc"] == before["long.nc"]  # the last good output is intact
    if where == "checkpoint":
        assert after == before  # nor any checkpoint file changed
    monkeypatch.setattr(os, "replace", real_replace)
    done = run(scene(), output=out, checkpoint=ck, resume=True, **KW)
    assert_same_result(done, reference)


# --- real processes, real signals ------------------------------------------------------
def cli(tmp_path, *args, **changes):
    return jaxshear_process(
        *("run", "long.toml", "--quiet", "--no-plot", "--batch-size", 2, "--chunk", 32, *args),
        cwd=tmp_path,
        **changes,
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    "point",
    [
        pytest.param("batch_written:3", marks=pytest.mark.extended),
        pytest.param("before_rename:4", marks=pytest.mark.extended),
        pytest.param("manifest_written:2", marks=pytest.mark.extended),
        "random",
    ],
)
def test_sigkill_at_any_moment_then_resume_is_bitwise_equal(tmp_path, reference, point):
    (tmp_path / "long.toml").write_text(SCENE)
    if point == "random":
        # a random moment, from a seed printed (shown with a failure) and settable with
        # JAXSHEAR_TEST_KILL_SEED to repeat it
        seed = int(
            os.environ.get("JAXSHEAR_TEST_KILL_SEED") or random.SystemRandom().getrandbits(32)
        )
        delay = random.Random(seed).uniform(2.0, 8.0)
        point = f"random (JAXSHEAR_TEST_KILL_SEED={seed}: SIGKILL after {delay:.3f} s)"
        print(point)
        proc = cli(tmp_path, "--checkpoint-chunks", "1")
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
    else:
        proc = cli(tmp_path, "--checkpoint-chunks", "1", JAXSHEAR_TEST_KILL_AT=point)
    proc.communicate(timeout=300)
    if proc.returncode == 0:  # the random kill came after the end: nothing to resume
        assert point.startswith("random"), point
    else:
        assert proc.returncode == -signal.SIGKILL, point
        # killed before its first checkpoint, a run is started again, else resumed (with
        # rare checkpoints: the kill and what it left are under test, not this run)
        again = ["--resume"] if (tmp_path / "long.nc.ckpt" / "manifest.json").exists() else []
        done = cli(tmp_path, "--checkpoint-chunks", 1000, *again)
        _, err = done.communicate(timeout=300)
        assert done.returncode == 0, (point, err)
    assert_same_result(jaxshear.open_result(tmp_path / "long.nc"), reference)
    assert not list(tmp_path.rglob("*.tmp")), point


@pytest.mark.slow
@pytest.mark.extended  # tests/test_rerun.py's SIGHUP stop, and the SIGKILL resume above
def test_sigterm_checkpoints_and_exits_then_resume_completes(tmp_path):
    """SIGTERM (a cluster's time limit): the run checkpoints at the next chunk boundary,
    writes its partial result, exits with 143; --resume completes it exactly."""
    long_scene = SCENE.replace("steps = 300", "steps = 3000")
    (tmp_path / "long.toml").write_text(long_scene)
    proc = cli(tmp_path, "--checkpoint-minutes", 60, "--checkpoint-chunks", 20)
    manifest = tmp_path / "long.nc.ckpt" / "manifest.json"
    deadline = time.monotonic() + 240
    while not manifest.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # the first batch is done: the run is in its loop
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    assert "continue with --resume" in err
    partial = jaxshear.open_result(tmp_path / "long.nc")
    assert partial.attrs["partial"] == 1
    done = cli(tmp_path, "--resume")
    _, err = done.communicate(timeout=300)
    assert done.returncode == 0, err
    whole = run(jaxshear.Scene.from_toml_string(long_scene), output=tmp_path / "whole.nc", **KW)
    assert_same_result(jaxshear.open_result(tmp_path / "long.nc"), whole)


def test_store_round_trip_and_atomic_write(tmp_path):
    store = Store(tmp_path / "x.nc")
    manifest = store.new_manifest("name = 'x'\n", None, {8: 2})
    arrays = {"t": np.int64(5), "ids": np.arange(2), "state.field": np.ones((2, 3, 4))}
    store.save_batch(manifest, 8, 0, arrays, finished=False)
    back = store.load_batch(store.load_manifest(), 8, 0)
    assert set(back) == set(arrays)
    np.testing.assert_array_equal(back["state.field"], arrays["state.field"])
    assert sorted(p.name for p in store.folder.iterdir()) == ["N8-b0-g1.npz", "manifest.json"]
    store.save_batch(manifest, 8, 0, {**arrays, "t": np.int64(6)}, finished=True)
    # the new file replaced the old one only once the manifest named it
    assert sorted(p.name for p in store.folder.iterdir()) == ["N8-b0-g2.npz", "manifest.json"]
    assert int(store.load_batch(store.load_manifest(), 8, 0)["t"]) == 6


def test_add_samples_gives_the_file_of_a_run_with_more_samples(tmp_path):
    """One size of a finished file gets more samples (run as a checkpointed part, then
    joined in place): the file equals a single run of the scene with those samples."""
    from jaxshear.runs.merging import add_samples

    base = scene(snapshots=jaxshear.Snapshots(), samples=[5, 2])
    path = tmp_path / "base.nc"
    run(base, output=path, **KW)
    bigger = base.replace(samples=(5, 4))
    want = run(bigger, output=tmp_path / "want.nc", **KW)
    part = tmp_path / "extra.nc"
    # stopped once after a chunk, then resumed: still the same file
    stopped = add_samples(
        path, 12, 4, part=part, checkpoint=Checkpointing(), stop=StopAfter(1), **KW
    )
    assert stopped.attrs["partial"] == 1
    assert jaxshear.scene_of(jaxshear.open_result(path)) == base  # untouched so far
    got = add_samples(path, 12, 4, part=part, checkpoint=Checkpointing(), **KW)
    assert_same_result(got, want)
    assert_same_result(jaxshear.open_result(path), want)
    with pytest.raises(RunError, match=r"total must be > the 4 samples of size 12, got 3"):
        add_samples(path, 12, 3)
    with pytest.raises(RunError, match=r"size must be one of the scene's sizes \[8, 12\], got 9"):
        add_samples(path, 9, 6)
    snap = tmp_path / "snap.nc"
    run(scene(), output=snap, **KW)
    with pytest.raises(RunError, match="does not extend scenes with snapshots"):
        add_samples(snap, 12, 6)
