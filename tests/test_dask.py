"""Runs on Dask (jaxshear.dask.cluster, jaxshear.dask.jobqueue), with real worker processes: the
merged result equals a single process bit for bit; a worker killed in the middle of a part
is replaced and the part resumes from its checkpoint; a part that kills every worker ends
the run in one line and keeps the finished parts; a second run of the same output refuses;
an unreachable scheduler, a bad cluster file and a worker without jaxshear are one line,
exit 2, nothing written; the SLURM job script that dask-jobqueue would submit."""

import os
import signal
import subprocess
import sys
import sysconfig
import threading
import time

import dask
import pytest
from conftest import assert_same_dataset, jaxshear_process, subprocess_env

import jaxshear
from jaxshear import cli
from jaxshear.dask import cluster, worker
from jaxshear.dask import parts as dask_parts
from jaxshear.dask.jobqueue import ClusterFileError, ClusterSpec
from jaxshear.files.checkpoint import CheckpointError, Store
from jaxshear.runs.planning import RunError

SCENE = """\
name = "dk"
sizes = [8, 12]
samples = [5, 3]
seed = 3
steps = 120

[grid]
linear_until = 4
points_per_decade = 5

[snapshots]
steps = [50]
samples = [0, 2]
"""
LONG = """\
name = "dl"
sizes = [16]
samples = [2]
seed = 5
steps = 1500
"""


def scene(text=SCENE):
    return jaxshear.Scene.from_toml_string(text)


def worker_env(**changes):
    """The workers' environment: the tests' compilation cache and quick compiles."""
    return subprocess_env(**changes)


@pytest.fixture(scope="module")
def client():
    c, cl = cluster.local_cluster(2, env=worker_env())
    yield cl
    cl.close()
    c.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return jaxshear.run(scene(), output=tmp_path_factory.mktemp("ref") / "dk.nc")


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "dl.nc"
    return jaxshear.run(scene(LONG), output=path, execution=jaxshear.Execution(chunk=16))


def test_split_runs_the_costly_parts_first_and_covers_every_sample():
    parts = dask_parts.split(scene(), 2)
    assert [p.name for p in parts] == ["N12.0-2", "N8.0-3", "N12.2-3", "N8.3-5"]
    assert [p.name for p in dask_parts.split(scene(), 2, task_samples=4)] == [
        "N12.0-3",  # 144 cells x 3 samples
        "N8.0-4",  # 64 x 4
        "N8.4-5",
    ]
    with pytest.raises(RunError, match="task_samples must be an integer >= 1, got 0"):
        dask_parts.split(scene(), 2, task_samples=0)


def test_two_workers_give_the_single_process_result(tmp_path, client, reference, capsys):
    out = tmp_path / "dk.nc"
    lines = []
    ds = jaxshear.run(
        scene(),
        output=out,
        client=client,
        log=lines.append,
        execution=jaxshear.Execution(progress=True),
    )
    bar = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    assert "parts 4/4" in bar  # one bar for the whole run, fed by the workers
    assert "100%" in bar
    assert_same_dataset(ds, reference, attrs=False)
    assert_same_dataset(jaxshear.open_result(out), reference, attrs=False)
    assert ds.attrs["dask_parts"] == 4
    assert ds.attrs["merged_from"] == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dk.nc"]  # parts merged, removed
    assert lines[0].startswith("Dask: 4 parts on 2 worker(s)")
    assert any("part N12.0-2: 2 samples in batches of" in m for m in lines)
    reports = ds.encoding["dask_reports"]
    assert {r["part"] for r in reports} == {"N12.0-2", "N8.0-3", "N12.2-3", "N8.3-5"}
    assert all(r["resumed_at"] == 0 for r in reports)
    again = jaxshear.run(scene(), output=out, client=client)
    assert again.encoding.get("up_to_date")


def _pid_running(client, prefix):
    """The PID of the worker running the task whose key starts with ``prefix``."""
    for addr, keys in client.processing().items():
        if any(str(k).startswith(prefix) for k in keys):
            return client.run(os.getpid, workers=[addr])[addr]
    return None


def _long_run_checkpointed(client, out):
    """Start the LONG scene on ``client`` in a thread (one part, a checkpoint every chunk)
    and wait for the part's first checkpoint. Returns (thread, box, part store): box gets
    "ds" or "error"."""
    box = {}

    def go():
        try:
            box["ds"] = jaxshear.run(
                scene(LONG),
                output=out,
                client=client,
                checkpoint=jaxshear.runs.runner.Checkpointing(every_chunks=1),
                task_samples=2,
                execution=jaxshear.Execution(chunk=16),
            )
        except BaseException as e:
            box["error"] = e

    thread = threading.Thread(target=go)
    thread.start()
    store = Store(out.with_name(out.name + ".parts") / "N16.0-2.nc")
    deadline = time.monotonic() + 120
    while not (store.exists() and worker._steps_done(store)):
        assert time.monotonic() < deadline, box
        assert thread.is_alive(), box
        time.sleep(0.02)
    return thread, box, store


def test_a_killed_worker_is_replaced_and_its_part_resumes(tmp_path, client, long_reference):
    out = tmp_path / "dl.nc"
    thread, box, store = _long_run_checkpointed(client, out)
    # the same output, at once: refused while the first run holds it
    with pytest.raises(CheckpointError, match="another jaxshear run"):
        jaxshear.run(scene(LONG), output=out, client=client)
    pid = _pid_running(client, "jaxshear-N16.0-2")
    assert pid is not None
    done_before = worker._steps_done(store)
    os.kill(pid, signal.SIGKILL)
    thread.join(180)
    assert "error" not in box, box.get("error")
    ds = box["ds"]
    (report,) = ds.encoding["dask_reports"]
    assert report["pid"] != pid
    assert 0 < done_before <= report["resumed_at"] < 1500  # resumed, not started over
    assert_same_dataset(ds, long_reference, attrs=False)


@pytest.mark.extended  # a variant of the killed-worker test: the worker leaves gracefully
def test_a_retiring_worker_hands_its_part_on(tmp_path, long_reference):
    """A worker that retires (its lifetime: a job's walltime) while it runs a part: the part
    checkpoints and stops there, the scheduler runs it again on another worker, which waits
    for the first attempt to let go of the part and resumes from its checkpoint."""
    c, cl = cluster.local_cluster(2, env=worker_env())
    try:
        thread, box, _ = _long_run_checkpointed(cl, tmp_path / "dl.nc")
        running = [a for a, keys in cl.processing().items() if keys]
        assert len(running) == 1
        cl.retire_workers(running)
        thread.join(180)
    finally:
        cl.close()
        c.close()
    assert "error" not in box, box.get("error")
    (report,) = box["ds"].encoding["dask_reports"]
    assert report["worker"] != running[0]
    assert 0 < report["resumed_at"] < 1500
    assert_same_dataset(box["ds"], long_reference, attrs=False)


@pytest.mark.extended  # 12 s; the default pass resumes a part after a killed worker
def test_a_stopped_run_checkpoints_its_parts_and_the_same_run_continues(
    tmp_path, client, long_reference
):
    out = tmp_path / "dl.nc"
    store = Store(tmp_path / "dl.nc.parts" / "N16.0-2.nc")
    kw = {
        "output": out,
        "execution": jaxshear.Execution(chunk=16),
        "checkpoint": jaxshear.Checkpointing(every_chunks=1),
        "task_samples": 2,
    }
    with pytest.raises(cluster.Stopped, match="stopped: the parts checkpointed in"):
        cluster.run_on_dask(scene(LONG), client, stop=lambda: worker._steps_done(store) > 0, **kw)
    assert not out.exists()
    stopped_at = worker._steps_done(store)
    assert 0 < stopped_at < 1500
    ds = cluster.run_on_dask(scene(LONG), client, **kw)
    (report,) = ds.encoding["dask_reports"]
    assert report["resumed_at"] >= stopped_at
    assert_same_dataset(ds, long_reference, attrs=False)


@pytest.mark.extended  # the command-line form of the stopped-run test above
def test_the_command_line_stops_on_ctrl_c_and_the_same_command_continues(tmp_path, long_reference):
    (tmp_path / "dl.toml").write_text(LONG)
    args = [
        "run",
        "dl.toml",
        "--workers",
        "2",
        "--chunk",
        "16",
        "--checkpoint-chunks",
        "1",
        "--task-samples",
        "2",
        "--no-plot",
    ]
    proc = jaxshear_process(*args, cwd=tmp_path)
    store = Store(tmp_path / "dl.nc.parts" / "N16.0-2.nc")
    deadline = time.monotonic() + 120
    while not (store.exists() and worker._steps_done(store)):
        assert time.monotonic() < deadline
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "jaxshear: stopped: the parts checkpointed in" in err
    assert not (tmp_path / "dl.nc").exists()
    stopped_at = worker._steps_done(store)
    assert 0 < stopped_at < 1500
    again = jaxshear_process(*args, cwd=tmp_path)
    out, err = again.communicate(timeout=180)
    assert again.returncode == 0, err
    assert "wrote" in out
    assert_same_dataset(jaxshear.open_result(tmp_path / "dl.nc"), long_reference, attrs=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dl.nc", "dl.toml"]


@pytest.mark.extended  # the killed-worker test above, with every retry killed too
def test_a_part_that_kills_every_worker_ends_the_run_and_keeps_the_others(
    tmp_path, client, reference
):
    out = tmp_path / "dk.nc"
    env = worker_env(JAXSHEAR_TEST_KILL_AT="part_N12")
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        c, bad = cluster.local_cluster(2, env=env)
        try:
            with pytest.raises(dask_parts.TaskError) as err:
                jaxshear.run(scene(), output=out, client=bad, task_samples=5)
        finally:
            bad.close()
            c.close()
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith("part N12.0-3 killed every worker that ran it (2 times;")
    assert "allowed-failures = 1" in text
    assert "run the same command again" in text
    assert not out.exists()
    parts = tmp_path / "dk.nc.parts"
    assert not (parts / "N12.0-3.nc").exists()
    n8 = parts / "N8.0-5.nc"
    finished = n8.exists() and not jaxshear.open_result(n8).attrs["partial"]
    # the same run again, on healthy workers: the finished part is not run again
    ds = jaxshear.run(scene(), output=out, client=client, task_samples=5)
    assert_same_dataset(ds, reference, attrs=False)
    done = {r["part"]: r["up_to_date"] for r in ds.encoding["dask_reports"]}
    assert done == {"N12.0-3": False, "N8.0-5": finished}


def test_a_part_that_raises_ends_the_run_in_one_line(tmp_path, client):
    """A part whose run fails (here its output path is a folder; a full disk takes the same
    way): the run ends at once, naming the part and the cause; exceptions are not retried."""
    out = tmp_path / "dk.nc"
    (tmp_path / "dk.nc.parts" / "N8.0-5.nc").mkdir(parents=True)
    with pytest.raises(dask_parts.TaskError) as err:
        jaxshear.run(scene(), output=out, client=client, task_samples=5)
    text = str(err.value)
    assert text.startswith("part N8.0-5 failed (RunError: output ")
    assert "is a folder" in text
    assert "\n" not in text
    assert not out.exists()


def test_an_unreachable_scheduler_is_one_line_exit_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cluster, "CONNECT_SECONDS", 1.0)
    path = tmp_path / "dk.toml"
    path.write_text(SCENE)
    code = cli.main(
        [
            "run",
            str(path),
            "-o",
            str(tmp_path / "o.nc"),
            "--scheduler",
            "tcp://127.0.0.1:9",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("jaxshear: error: cannot reach the Dask scheduler at")
    assert "\n" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dk.toml"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            'kind = "condor"\ncores = 4\nmemory = "8GB"\nwalltime = "01:00:00"\n',
            "cluster file: kind must be one of slurm, pbs, sge, lsf, got 'condor'",
        ),
        (
            'kind = "slurm"\ncores = 4\nwalltime = "01:00:00"\n',
            "cluster file: memory is missing (required: kind, cores, memory, walltime)",
        ),
        (
            'kind = "slurm"\ncores = 4\nmemory = "8GB"\nwalltime = "1 hour"\n',
            "cluster file: walltime must be HH:MM:SS (or D-HH:MM:SS, or HH:MM), got '1 hour'",
        ),
        (
            'kind = "slurm"\ncores = 0\nmemory = "8GB"\nwalltime = "01:00:00"\n',
            "cluster file: cores must be an integer >= 1, got 0",
        ),
        (
            'kind = "slurm"\ncores = 4\nmemory = "8GB"\nwalltime = "01:00:00"\nqueues = "x"\n',
            "cluster file: unknown key 'queues'",
        ),
    ],
)
def test_a_bad_cluster_file_is_one_line_exit_2(tmp_path, capsys, text, message):
    (tmp_path / "c.toml").write_text(text)
    (tmp_path / "dk.toml").write_text(SCENE)
    code = cli.main(
        [
            "run",
            str(tmp_path / "dk.toml"),
            "-o",
            str(tmp_path / "o.nc"),
            "--cluster",
            str(tmp_path / "c.toml"),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith(f"jaxshear: error: {message}")
    assert "\n" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml", "dk.toml"]


def test_a_worker_that_cannot_import_jaxshear_is_one_line(tmp_path):
    """A worker started by hand in a Python without jaxshear (its packages, but not the
    project: -S skips the site hooks, the editable install among them)."""
    from distributed import Client, LocalCluster

    scheduler = LocalCluster(n_workers=0, dashboard_address=":0")
    env = {**os.environ, "PYTHONPATH": sysconfig.get_paths()["purelib"]}
    worker = subprocess.Popen(
        [
            sys.executable,
            "-S",
            "-m",
            "distributed.cli.dask_worker",
            scheduler.scheduler_address,
            "--nthreads",
            "1",
            "--no-nanny",
            "--no-dashboard",
        ],
        env=env,
        cwd=tmp_path,
        stderr=subprocess.DEVNULL,
    )
    c = Client(scheduler, set_as_default=False)
    try:
        c.wait_for_workers(1, timeout=60)
        with pytest.raises(RunError) as err:
            jaxshear.run(scene(), output=tmp_path / "dk.nc", client=c)
    finally:
        worker.terminate()
        worker.wait(30)
        c.close()
        scheduler.close()
    assert str(err.value) == (
        "a Dask worker cannot import jaxshear (ModuleNotFoundError: No module named "
        "'jaxshear'): install jaxshear in the workers' Python environment"
    )
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith("dask-")] == []


CLUSTER_FILE = """\
kind = "slurm"
cores = 16
memory = "64GB"
walltime = "04:00:00"
jobs = 3
queue = "normal"
account = "phys123"
job_extra_directives = ["--constraint=cpu"]
job_script_prologue = ["source /opt/venvs/jaxshear/bin/activate"]
"""


def test_the_slurm_job_script_from_a_cluster_file(tmp_path):
    (tmp_path / "c.toml").write_text(CLUSTER_FILE)
    spec = ClusterSpec.from_toml(tmp_path / "c.toml")
    assert spec.workers == 3
    made = spec.make()
    try:
        script = made.job_script()
    finally:
        made.close()
    lines = script.splitlines()
    for directive in (
        "-p normal",
        "-A phys123",
        "-n 1",
        "--cpus-per-task=16",
        "-t 04:00:00",
        "--constraint=cpu",
    ):
        assert f"#SBATCH {directive}" in lines, directive
    assert any(line.startswith("#SBATCH --mem=") for line in lines)
    assert "source /opt/venvs/jaxshear/bin/activate" in lines
    (command,) = [line for line in lines if "distributed.cli.dask_worker" in line]
    args = command.split()
    # one task thread per worker (the last --nthreads wins), retired before the walltime
    assert args[len(args) - 1 - args[::-1].index("--nthreads") + 1] == "1"
    assert args[args.index("--lifetime") + 1] == f"{4 * 3600 - 300}s"
    assert "--memory-limit" in args
    assert "--nanny" in args
    with pytest.raises(ClusterFileError, match="give jobs or an \\[adapt\\] table, not both"):
        ClusterSpec.from_dict({**spec_dict(), "jobs": 2, "adapt": {"maximum": 4}})
    adaptive = ClusterSpec.from_dict({**spec_dict(), "adapt": {"minimum": 0, "maximum": 4}})
    assert adaptive.workers == 4


def spec_dict():
    return {"kind": "slurm", "cores": 4, "memory": "8GB", "walltime": "01:00:00"}


def test_dask_options_are_refused_where_they_do_not_apply(tmp_path, capsys):
    (tmp_path / "dk.toml").write_text(SCENE)
    base = ["run", str(tmp_path / "dk.toml"), "-o", str(tmp_path / "o.nc")]
    assert cli.main([*base, "--task-samples", "2"]) == 2
    assert "--task-samples applies with --workers" in capsys.readouterr().err
    assert cli.main([*base, "--workers", "2", "--samples", "0:2"]) == 2
    assert "--samples does not apply to a run on Dask" in capsys.readouterr().err
    with pytest.raises(RunError, match="samples does not apply to a run on a Dask cluster"):
        jaxshear.run(scene(), output=tmp_path / "o.nc", client=object(), samples=(0, 2))
    with pytest.raises(RunError, match="task_samples applies to runs on a Dask cluster"):
        jaxshear.run(scene(), write=False, task_samples=2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dk.toml"]
