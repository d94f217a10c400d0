"""Runs beyond one process: a scene's parts, each one size and one range of its samples,
run as Dask tasks (:func:`run_on_dask`) on a local cluster of worker processes, on a
scheduler the user runs, or on a batch-scheduler cluster through dask-jobqueue
(:mod:`jaxshear.dask.jobqueue`), then merged into one result.

Every part is an ordinary run (:func:`jaxshear.run` with ``samples=(start, stop)``) of the
scene restricted to its size, written with its own checkpoint folder into ``OUT.parts/``
beside the output: a task that is run again after its worker died resumes from the part's
last checkpoint. Sample i of size N depends on (seed, i) only, so the merged result
(:func:`jaxshear.runs.merging.merge`) equals a run of the whole scene in one process, bit for
bit. What runs where, what is known to go wrong with JAX under Dask and how it is handled:
docs/distributed.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import sys
import threading
import time
from pathlib import Path

from jaxshear.dask.parts import (
    CONNECT_SECONDS,
    IMPORT_CHECK,
    PROGRESS_TOPIC,
    Part,
    Probe,
    Task,
    TaskError,
    WorkerSetup,
    parts_folder,
    split,
)
from jaxshear.dask.worker import probe, run_part
from jaxshear.ensemble.options import Checkpointing, Execution
from jaxshear.files.checkpoint import Store, output_lock
from jaxshear.files.scene import Scene
from jaxshear.runs.planning import RunError, human_bytes


# --- the client side --------------------------------------------------------------------
def run(
    scene: Scene,
    *,
    output=None,
    execution: Execution | None = None,
    checkpoint: Checkpointing | bool | None = None,
    client=None,
    write: bool = True,
    resume: bool = False,
    samples: tuple[int, int] | None = None,
    stop=None,
    log=None,
    keep_state: bool = False,
    force: bool = False,
    task_samples: int | None = None,
):
    """Run a scene and return its observables as an xarray Dataset: ``jaxshear.run``.

    How it executes is one :class:`jaxshear.Execution` (batch_size, chunk, memory_budget,
    progress) and when it checkpoints one :class:`Checkpointing`; the other keywords are
    the run's own. Without ``client``, in this process (:func:`jaxshear.runs.runner.run`
    documents every keyword). With ``client`` (a ``dask.distributed.Client``), the scene's
    parts (one size and a range of at most ``task_samples`` of its samples each) run as
    tasks on its workers and are merged into the output (:func:`run_on_dask`): the same
    data and coordinates. ``memory_budget`` is then per worker, ``checkpoint`` applies to
    every part; ``samples``, ``keep_state``, ``stop``, ``resume``, ``write=False`` and
    ``checkpoint=False`` do not apply and are refused.
    """
    from jaxshear.runs import runner

    if client is None:
        if task_samples is not None:
            raise RunError("task_samples applies to runs on a Dask cluster (client=) only")
        return runner.run(
            scene,
            output=output,
            execution=execution,
            checkpoint=checkpoint,
            write=write,
            resume=resume,
            samples=samples,
            stop=stop,
            log=log,
            keep_state=keep_state,
            force=force,
        )
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a jaxshear.Scene, got {type(scene).__name__}")
    for name, value, why in (
        ("samples", samples, "a cluster run splits the samples itself"),
        ("keep_state", keep_state, "a cluster run keeps no final state"),
        ("stop", stop, "a cluster run is stopped by stopping its client"),
        ("resume", resume, "a cluster run always continues its parts"),
    ):
        if value not in (None, False):
            raise RunError(f"{name} does not apply to a run on a Dask cluster ({why})")
    if write is False:
        raise RunError("a run on a Dask cluster writes its output (write=False does not apply)")
    if checkpoint is False:
        raise RunError(
            "a run on a Dask cluster checkpoints its parts (checkpoint=False does not apply)"
        )
    return run_on_dask(
        scene,
        client,
        output=output,
        execution=execution,
        checkpoint=checkpoint if isinstance(checkpoint, Checkpointing) else None,
        task_samples=task_samples,
        log=log,
        force=force,
    )


def connect(scheduler: str):
    """A Client of the scheduler at ``scheduler``; RunError (one line) if it cannot be
    reached within CONNECT_SECONDS."""
    from distributed import Client

    try:
        return Client(scheduler, timeout=CONNECT_SECONDS, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise RunError(
            f"cannot reach the Dask scheduler at {scheduler!r} within {CONNECT_SECONDS:g} s "
            f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else 'no answer'})"
        ) from None


def local_cluster(workers: int, memory_limit="auto", env: dict | None = None):
    """A LocalCluster of ``workers`` worker processes (spawned, one task thread each, its
    HTTP server on a free port; ``env``: environment variables set in every worker before
    it starts) and its Client."""
    import dask
    from distributed import Client, LocalCluster

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise RunError(f"workers must be an integer >= 1, got {workers!r}")
    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}):
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # its HTTP server on a free port: a second cluster's
            memory_limit=memory_limit,  # default port would be taken (a warning)
            **({} if env is None else {"env": env}),
        )
    return cluster, Client(cluster, set_as_default=False)


class _Bar:
    """One progress bar for the whole run, fed by the workers' reports (sample-steps); or,
    with a callable, (sample-steps done, sample-steps in all) handed to it."""

    def __init__(self, parts: list[Part], enabled):
        self.work = {p.name: p.work for p in parts}
        self.done: dict[str, float] = {}
        self.finished = 0
        self.lock = threading.Lock()
        self.bar = None
        self.report_to = enabled if callable(enabled) else None
        if enabled is None:
            enabled = sys.stderr.isatty()
        if enabled and self.report_to is None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=sum(self.work.values()),
                unit="sample-step",
                unit_scale=True,
                file=sys.stderr,
                dynamic_ncols=True,
                smoothing=0.1,
            )
            self._post()

    def _post(self):
        self.bar.set_postfix_str(f"parts {self.finished}/{len(self.work)}", refresh=False)

    def report(self, event):
        msg = event[1] if isinstance(event, tuple) else event
        if not isinstance(msg, dict) or msg.get("part") not in self.work:
            return
        frac = msg["done"] / max(1, msg["total"])
        self.set(msg["part"], frac)

    def set(self, name: str, frac: float):
        with self.lock:
            self.done[name] = max(self.done.get(name, 0.0), frac)
            n = sum(self.work[k] * f for k, f in self.done.items())
            if self.bar is not None:
                self.bar.update(n - self.bar.n)
            if self.report_to is not None:
                self.report_to(n, sum(self.work.values()))

    def part_done(self, name: str):
        self.set(name, 1.0)
        with self.lock:
            self.finished += 1
            if self.bar is not None:
                self._post()
                self.bar.refresh()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _check_parts_folder(folder: Path, scene: Scene, force: bool) -> None:
    """The parts folder belongs to this scene (its scene.toml), or is made for it."""
    from jaxshear.runs.reruns import _differences, _scene_key

    marker = folder / "scene.toml"
    if force:
        return
    if marker.exists():
        old = Scene.from_toml_string(marker.read_text())
        if _scene_key(old) != _scene_key(scene) or old.steps_per_size != scene.steps_per_size:
            raise RunError(
                f"{folder} holds the parts of another scene (it differs in "
                f"{', '.join(_differences(old, scene)) or 'steps'}): finish that run, or "
                "--force to discard them"
            )


def _make_parts_folder(folder: Path, scene: Scene, force: bool) -> None:
    from jaxshear.files.checkpoint import atomic_write

    if force and folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)
    marker = folder / "scene.toml"
    if not marker.exists():
        atomic_write(marker, scene.to_toml().encode())


def _cause(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


def run_on_dask(
    scene: Scene,
    client,
    *,
    output=None,
    execution: Execution | None = None,
    checkpoint: Checkpointing | None = None,
    task_samples: int | None = None,
    devices: int | None = None,
    local_workers: int | None = None,
    workers: int | None = None,
    log=None,
    force: bool = False,
    stop=None,
):
    """Run a scene's parts as tasks on ``client`` (a ``dask.distributed.Client``) and merge
    them into ``output`` (default: the scene's output path). See the module docstring;
    :func:`jaxshear.run` with ``client=`` calls this.

    execution: batch_size, chunk, progress (a bar, or a callable given (steps done, steps
        in all) over every part) and memory_budget, bytes per worker (default: 80% of each
        worker's memory limit, or of the memory available where it has none); it travels
        to the workers as it is (without its progress). checkpoint: when each part
        checkpoints (default ``Checkpointing()``). devices: CPU devices per worker (default: one
        per core it may use). local_workers: the workers of a local cluster made for this
        run (then each is pinned to its share of the cores). workers: how many workers to
        split the samples for (default: local_workers, else those the scheduler has now).
    stop: a callable polled while the parts run; True asks every running part to
        checkpoint and stop (then Stopped is raised).
    Raises RunError before anything runs (bad settings, another run writing the output, no
    worker can import jaxshear), TaskError when a part fails (the finished parts are kept).
    """
    from jaxshear.runs.merging import merge
    from jaxshear.runs.reruns import (
        check_output_path,
        refuse_existing_output,
        remove_stale_temporaries,
        up_to_date,
    )

    execution = Execution() if execution is None else execution
    if not isinstance(execution, Execution):
        raise TypeError(f"execution must be a jaxshear.Execution, got {execution!r}")
    if execution.devices is not None:
        raise RunError("execution.devices does not apply to a run on a Dask cluster (devices=)")
    checkpoint = Checkpointing() if checkpoint is None else checkpoint
    progress = execution.progress
    sent = dataclasses.replace(execution, progress=None)  # what the tasks carry
    out = Path(output if output is not None else scene.output_path)
    check_output_path(out)
    if local_workers is not None and devices is None:
        devices = max(1, _cores() // local_workers)
    n_workers = workers or local_workers
    if n_workers is None:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    parts = split(scene, n_workers, task_samples)
    folder = parts_folder(out)
    with output_lock(out):
        remove_stale_temporaries(out)
        if force:
            Store(out).remove()
        else:
            current = up_to_date(out, scene, None, Store(out), False)
            if current is not None:
                if log is not None:
                    log(f"{out} is up to date (the finished result of this scene): nothing to run")
                return current
            refuse_existing_output(out, scene, None, False)
        _check_parts_folder(folder, scene, force)
        setup = WorkerSetup(
            devices=devices, local_workers=local_workers, compile_cache=str(folder / "jax-cache")
        )
        base = {"scene": scene.to_toml(), "execution": sent, "checkpoint": checkpoint}
        # First, whether the workers can import jaxshear at all: a task whose function
        # cannot be unpickled breaks the worker's connection (it dies, and without a nanny
        # the task waits forever), so the first task is a builtin given the import to do.
        first = client.submit(eval, IMPORT_CHECK, pure=False)
        try:
            first.result()
        except ImportError as e:
            raise RunError(
                f"a Dask worker cannot import jaxshear ({_cause(e)}): install jaxshear in "
                "the workers' Python environment"
            ) from None
        finally:
            first.release()
        first = client.submit(
            probe,
            Probe(**base, setup=setup, parts=tuple((p.size, p.start, p.stop) for p in parts)),
            pure=False,
        )
        try:
            about = first.result()
        except RunError:
            raise
        except Exception as e:
            raise RunError(f"the first task on the cluster failed ({_cause(e)})") from None
        finally:
            first.release()
        import jaxshear

        if about["jaxshear"] != jaxshear.__version__:
            raise RunError(
                f"the workers run jaxshear {about['jaxshear']}, this process "
                f"{jaxshear.__version__}: install the same version on both"
            )
        _make_parts_folder(folder, scene, force)
        if log is not None:
            limit = about["memory_limit"]
            log(
                f"Dask: {len(parts)} parts on {n_workers} worker(s) (jaxshear {about['jaxshear']}"
                f", JAX {about['jax']}, {about['devices']} CPU device(s) per worker, memory "
                f"limit {human_bytes(limit) if limit else 'none'} per worker, budget "
                f"{human_bytes(about['budget']) if about['budget'] else 'none'}); parts in {folder}"
            )
            for p in parts:
                q = about["plans"][p.name]
                log(
                    f"  part {p.name}: {p.stop - p.start} samples in batches of {q['batch']}, a "
                    f"worker holds about {human_bytes(q['bytes_per_batch'] + q['host_bytes'])}"
                )
        from distributed import Event

        event_name = f"jaxshear-stop-{os.getpid()}-{time.time_ns()}"
        event = Event(event_name, client=client)
        setup = dataclasses.replace(setup, stop_event=event_name)
        bar = _Bar(parts, progress)
        client.subscribe_topic(PROGRESS_TOPIC, bar.report)
        futures = {}
        for rank, p in enumerate(parts):
            task = Task(
                **base,
                setup=setup,
                size=p.size,
                start=p.start,
                stop=p.stop,
                path=str(folder / f"{p.name}.nc"),
            )
            fut = client.submit(
                run_part,
                task,
                key=f"jaxshear-{p.name}-{os.getpid()}-{time.time_ns()}",
                pure=False,
                retries=0,
                priority=len(parts) - rank,
            )
            futures[fut] = p
        reports = []
        try:
            reports = _gather(client, futures, bar, folder, stop, event)
        finally:
            bar.close()
            with contextlib.suppress(Exception):
                client.unsubscribe_topic(PROGRESS_TOPIC)
        paths = [folder / f"{p.name}.nc" for p in parts]
        ds = merge(
            paths,
            output=out,
            scene=scene,
            attrs={"dask_parts": len(parts), "dask_workers": n_workers},
        )
        ds.encoding["dask_reports"] = reports
        shutil.rmtree(folder, ignore_errors=True)
        return ds


class Stopped(Exception):
    """The run was asked to stop: its parts checkpointed (the message says where)."""


def _gather(client, futures: dict, bar: _Bar, folder: Path, stop, event) -> list[dict]:
    """Wait for every part, in whatever order they finish; TaskError at the first that
    fails (the others are cancelled); when ``stop()`` says so, ask the parts to checkpoint
    and stop (``event``), wait for them, and raise Stopped."""
    from distributed.scheduler import KilledWorker

    reports, pending = [], dict(futures)
    stopping = None
    while pending:
        finished = [f for f in pending if f.done()]
        for fut in finished:
            p = pending.pop(fut)
            try:
                report = fut.result()
            except KeyboardInterrupt:
                raise
            except BaseException as e:
                for other in futures:
                    other.cancel()
                kept = (
                    f"{len(list(folder.glob('N*.nc')))} part file(s) and "
                    f"{len(list(folder.glob('N*.nc.ckpt')))} checkpoint(s) kept in {folder}"
                )
                if isinstance(e, KilledWorker):
                    import dask

                    allowed = dask.config.get("distributed.scheduler.allowed-failures")
                    why = (
                        f"part {p.name} killed every worker that ran it ({allowed + 1} times; "
                        f"distributed.scheduler.allowed-failures = {allowed})"
                    )
                elif "connection-lost" in str(e) or client.status not in (
                    "running",
                    "newly-created",
                ):
                    why = f"the connection to the Dask scheduler was lost while part {p.name} ran"
                else:
                    why = f"part {p.name} failed ({_cause(e)})"
                raise TaskError(f"{why}; {kept}: run the same command again to continue") from None
            reports.append(report)
            if not report.get("stopped"):
                bar.part_done(p.name)
        if not pending:
            break
        if stopping is None and stop is not None and stop():
            stopping = time.monotonic()
            event.set()
            for fut in pending:  # parts not started yet: nothing to save
                if not _started(client, fut):
                    fut.cancel()
            pending = {f: p for f, p in pending.items() if not f.cancelled()}
        if not finished:
            time.sleep(0.1)
    if stopping is not None:
        raise Stopped(
            f"stopped: the parts checkpointed in {folder}; run the same command again to continue"
        )
    return reports


def _started(client, fut) -> bool:
    """Whether a task is running on (or was handed to) a worker."""
    try:
        processing = client.processing()
    except Exception:
        return True
    return any(fut.key in keys for keys in processing.values())


def _cores() -> int:
    from jaxshear.core.devices import cores

    return cores()
