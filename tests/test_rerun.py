"""What a rerun, a refused run and an interrupted run leave behind: finished runs leave
only their results, a finished scene is up to date, other scenes are refused naming the
way out, lock files go with their process, a refused resume changes nothing on disk,
outputs are checked before any work, and Ctrl-C / SIGHUP checkpoint."""

import json
import os
import re
import shutil
import signal
import time

import pytest
from conftest import StopAfter, jaxshear_process
from conftest import assert_same_dataset as assert_same

import jaxshear
from jaxshear import cli
from jaxshear.runs import runner
from jaxshear.runs.merging import add_samples
from jaxshear.runs.runner import Checkpointing, RunError, run

SCENE = """\
name = "re"
sizes = [8, 12]
samples = [5, 3]
seed = 3
steps = 120

[grid]
linear_until = 4
points_per_decade = 5
"""
KW = {"execution": jaxshear.Execution(batch_size=2, chunk=16)}


def scene(**changes):
    return jaxshear.Scene.from_toml_string(SCENE).replace(**changes)


def leftovers(folder):
    """Everything in a folder but the result files."""
    return sorted(p.name for p in folder.iterdir() if not p.name.endswith(".nc"))


def snapshot(folder):
    return {
        str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(folder.rglob("*"))
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return run(scene(), output=tmp_path_factory.mktemp("ref") / "re.nc", **KW)


def test_a_finished_run_leaves_only_its_result_and_a_rerun_is_up_to_date(tmp_path, monkeypatch):
    out = tmp_path / "re.nc"
    every_chunk = Checkpointing(every_chunks=1)
    run(scene(), output=out, checkpoint=every_chunk, **KW)
    assert leftovers(tmp_path) == []  # no checkpoint folder, no lock file
    before = out.read_bytes()
    monkeypatch.setattr(runner._Run, "go", lambda self: pytest.fail("ran again"))
    lines = []
    ds = run(scene(), output=out, log=lines.append, **KW)
    assert ds.encoding["up_to_date"] is True
    assert lines == [
        f"{out} is up to date (the finished result of this scene): nothing to run; "
        "--force recomputes it"
    ]
    assert out.read_bytes() == before
    assert leftovers(tmp_path) == []


def test_force_recomputes_and_keep_state_keeps_the_final_state(tmp_path, reference):
    out = tmp_path / "re.nc"
    run(scene(seed=4), output=out, **KW)
    with pytest.raises(
        RunError,
        match=r"another scene \(it differs in seed\): write elsewhere "
        r"with -o, or --force to replace it",
    ):
        run(scene(), output=out, **KW)
    assert leftovers(tmp_path) == []  # a refused run leaves no lock file either
    ds = run(scene(), output=out, force=True, keep_state=True, **KW)
    assert_same(ds, reference)
    manifest = json.loads((tmp_path / "re.nc.ckpt" / "manifest.json").read_text())
    assert manifest["finished"] is True
    # a longer scene: refused without --resume (it names it), extended with it
    with pytest.raises(RunError, match=r"final state of a finished run of this scene is kept"):
        run(scene(steps=150), output=out, **KW)
    longer = run(scene(steps=150), output=out, resume=True, **KW)
    assert_same(longer, run(scene(steps=150), output=tmp_path / "whole.nc", **KW))
    assert leftovers(tmp_path) == []


def test_a_finished_result_without_state_cannot_be_extended(tmp_path):
    out = tmp_path / "re.nc"
    run(scene(), output=out, **KW)
    for resume in (False, True):
        with pytest.raises(
            RunError,
            match=r"final state was not kept, so it cannot be extended: "
            r"--force recomputes it \(add --keep-state",
        ):
            run(scene(steps=150), output=out, resume=resume, **KW)


def test_a_foreign_file_is_not_overwritten(tmp_path):
    out = tmp_path / "re.nc"
    out.write_text("my notes\n")
    with pytest.raises(RunError, match=r"not a readable jaxshear result .*-o, or --force"):
        run(scene(), output=out, **KW)
    assert out.read_text() == "my notes\n"


def test_a_refused_resume_from_an_older_manifest_changes_nothing(tmp_path, reference):
    """A backup-restored older manifest names a batch file that a later checkpoint
    replaced: the resume is refused and no file is deleted or changed."""
    out = tmp_path / "re.nc"
    ck = Checkpointing(every_chunks=1)
    manifest = tmp_path / "re.nc.ckpt" / "manifest.json"
    run(scene(), output=out, checkpoint=ck, stop=StopAfter(3), **KW)
    old = manifest.read_bytes()
    run(scene(), output=out, checkpoint=ck, stop=StopAfter(4), resume=True, **KW)
    manifest.write_bytes(old)  # the restored backup
    before = snapshot(tmp_path)
    with pytest.raises(RunError, match=r"is missing"):
        run(scene(), output=out, checkpoint=ck, resume=True, **KW)
    assert snapshot(tmp_path) == before


def test_resume_from_an_older_valid_manifest_is_exact(tmp_path, reference):
    out = tmp_path / "re.nc"
    ck = Checkpointing(every_chunks=1)
    folder = tmp_path / "re.nc.ckpt"
    run(scene(), output=out, checkpoint=ck, stop=StopAfter(2), **KW)
    backup = tmp_path / "backup"
    shutil.copytree(folder, backup)
    run(scene(), output=out, checkpoint=ck, stop=StopAfter(5), resume=True, **KW)
    shutil.rmtree(folder)
    shutil.copytree(backup, folder)
    shutil.rmtree(backup)
    assert_same(run(scene(), output=out, checkpoint=ck, resume=True, **KW), reference)


def test_add_samples_then_resume_of_the_old_state_is_refused(tmp_path):
    out = tmp_path / "re.nc"
    run(scene(), output=out, keep_state=True, **KW)
    add_samples(out, 12, 4, part=tmp_path / "extra.nc", **KW)
    grown = jaxshear.open_result(out)
    assert list(grown["n_samples"].values) == [5, 4]
    with pytest.raises(
        RunError,
        match=r"replaced after its checkpoint was made .*differs from "
        r"the checkpoint's in samples",
    ):
        run(scene(steps=150), output=out, resume=True, **KW)
    with pytest.raises(RunError, match=r"differs in samples"):
        run(jaxshear.scene_of(grown).replace(steps=150), output=out, resume=True, **KW)
    assert list(jaxshear.open_result(out)["n_samples"].values) == [5, 4]


@pytest.mark.parametrize(
    ("output", "message"),
    [
        (".", r"output '\.' is a folder: give a file path"),
        ("sub/", r"output 'sub/' is a folder"),
        ("x" * 240 + ".nc", r"output file name must be at most 223 bytes .*got 243 bytes"),
        ("afile/re.nc", r"output folder '.*afile' is a file, not a folder"),
    ],
)
def test_output_paths_are_checked_before_any_work(tmp_path, monkeypatch, output, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("")
    monkeypatch.setattr(runner, "plan", lambda *a, **k: pytest.fail("planned"))
    with pytest.raises(RunError, match=message):
        run(scene(), output=output, **KW)


def test_cli_bad_inputs_are_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "latin1.toml").write_bytes('name = "d\xe9mo"\nsteps = 3\n'.encode("latin-1"))
    (tmp_path / "long.toml").write_text(f'name = "{"n" * 5000}"\nsteps = 3\n')
    cases = [
        (["run", "latin1.toml"], r"is not UTF-8 text \(byte 0xe9 at position 9\)"),
        (["run", "long.toml"], r"name must be at most 200 bytes"),
        (["run", str(tmp_path)], r"is a folder, not a file"),
        (["run", "-o", "."], r"is a folder: give a file path"),
    ]
    for argv, message in cases:
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert len(err) < 300, err
        assert re.search(message, err), err


def test_ctrl_c_in_the_python_api_checkpoints_then_interrupts(tmp_path, reference):
    # Python's own handler, as in an interactive session (a process started in the
    # background of a non-interactive shell inherits SIGINT ignored)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        _ctrl_c_checkpoints_then_interrupts(tmp_path, reference)
    finally:
        signal.signal(signal.SIGINT, before)


def _ctrl_c_checkpoints_then_interrupts(tmp_path, reference):
    out = tmp_path / "re.nc"
    calls = {"n": 0}

    def press_ctrl_c():
        calls["n"] += 1
        if calls["n"] == 4:
            os.kill(os.getpid(), signal.SIGINT)
        return False

    with pytest.raises(KeyboardInterrupt, match="checkpointed"):
        run(scene(), output=out, stop=press_ctrl_c, **KW)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    partial = jaxshear.open_result(out)
    assert partial.attrs["partial"] == 1
    assert_same(run(scene(), output=out, resume=True, **KW), reference)


def test_periodic_checkpoints_by_time_also_within_a_single_batch(tmp_path, monkeypatch):
    """The default checkpoints every few minutes, also inside one batch (a kill then loses
    at most that much): simulated with a clock that runs 6 minutes per reading."""
    assert Checkpointing().every_minutes <= 5
    clock = iter(range(0, 10**9, 360))
    monkeypatch.setattr(runner.time, "monotonic", lambda: next(clock))
    out = tmp_path / "re.nc"
    manifest = tmp_path / "re.nc.ckpt" / "manifest.json"
    seen = []

    def look():  # polled after each chunk, after any checkpoint it made
        seen.append(json.loads(manifest.read_text())["batches"]["8/0"]["t"])
        return len(seen) == 3

    one = scene(sizes=[8], samples=[3], steps=120)
    ds = run(one, output=out, stop=look, execution=jaxshear.Execution(batch_size=3, chunk=16))
    assert seen == [16, 32, 48]
    assert ds.attrs["step_reached"] == 48


@pytest.mark.slow
def test_sighup_checkpoints_and_exits_129(tmp_path):
    """A closed ssh session (SIGHUP) stops a run like SIGTERM: checkpoint, exit 129."""
    (tmp_path / "re.toml").write_text(SCENE.replace("steps = 120", "steps = 4000"))
    proc = jaxshear_process(
        *("run", "re.toml", "--quiet", "--no-plot", "--batch-size", 2, "--chunk", 16),
        *("--checkpoint-chunks", 10),
        cwd=tmp_path,
    )
    manifest = tmp_path / "re.nc.ckpt" / "manifest.json"
    deadline = time.monotonic() + 240
    while not manifest.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 129, err
    assert "continue with --resume" in err
    assert jaxshear.open_result(tmp_path / "re.nc").attrs["partial"] == 1
    assert not (tmp_path / ".re.nc.lock").exists()


def test_a_resumed_run_keeps_showing_every_size_in_its_partial_output(tmp_path, monkeypatch):
    out = tmp_path / "re.nc"
    ck = Checkpointing(every_chunks=1)
    # size 8 runs 3 batches of 8 chunks: the 27th poll stops the run inside size 12
    part = run(scene(), output=out, checkpoint=ck, stop=StopAfter(26), **KW)
    assert list(part["size"].values) == [8, 12]
    written = []
    real = runner.write_netcdf
    monkeypatch.setattr(
        runner,
        "write_netcdf",
        lambda ds, path: (written.append(list(ds["size"].values)), real(ds, path)),
    )
    run(scene(), output=out, checkpoint=ck, resume=True, **KW)
    assert written
    assert all(sizes == [8, 12] for sizes in written), written


def test_up_to_date_removes_only_its_own_stale_checkpoint(tmp_path):
    """A run killed after writing its final result leaves its checkpoint: the next rerun
    (up to date) removes it; the checkpoint of another scene beside it is left alone."""
    out = tmp_path / "re.nc"
    run(scene(), output=out, **KW)
    for other, removed in ((scene(), True), (scene(steps=150), False)):
        part = tmp_path / "part" / "re.nc"
        run(other, output=part, checkpoint=Checkpointing(every_chunks=1), stop=StopAfter(2), **KW)
        shutil.move(part.with_name("re.nc.ckpt"), out.with_name("re.nc.ckpt"))
        shutil.rmtree(part.parent)
        assert run(scene(), output=out, **KW).encoding["up_to_date"] is True
        assert out.with_name("re.nc.ckpt").exists() is not removed
