"""The worker side of a Dask run: a worker process configured for JAX once (devices,
cores, memory budget), and one part run as an ordinary resumable run, reporting its
progress (docs/distributed.md)."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import threading
import time
from pathlib import Path

from jaxshear.dask.parts import (
    LOCK_WAIT_SECONDS,
    PROGRESS_TOPIC,
    REPORT_SECONDS,
    WORKER_BUDGET_FRACTION,
    Probe,
    Task,
    WorkerSetup,
    part_scene,
)
from jaxshear.ensemble.options import Execution
from jaxshear.files.checkpoint import LockHeld, Store, fault_point
from jaxshear.files.scene import Scene
from jaxshear.runs.planning import RunError

# --- the worker side --------------------------------------------------------------------
_TASK_LOCK = threading.Lock()  # one part at a time per process, whatever its threads
_CONFIGURED: dict = {}


def _configure_process(setup: WorkerSetup, cores) -> None:
    """Before JAX starts in this worker process: its cores (a local cluster pins each
    worker to its own), its CPU device count and the persistent compilation cache."""
    if _CONFIGURED:
        if _CONFIGURED["devices"] != setup.devices and setup.devices is not None:
            raise RunError(
                f"this worker's JAX runs {_CONFIGURED['devices']} CPU devices, the task asks "
                f"for {setup.devices}"
            )
        return
    from jaxshear.core import devices

    _one_gpu_each(setup)
    if cores is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cores)
    n = setup.devices or devices.cores()
    try:
        devices.use_cpu_cores(n)
    except RuntimeError as e:
        raise RunError(f"worker: {e}") from None
    import jax

    cache = setup.compile_cache
    if cache is not None and not os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        with contextlib.suppress(AttributeError, ValueError):
            jax.config.update("jax_compilation_cache_dir", cache)
            jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    _CONFIGURED["devices"] = n


def _nvidia_gpus() -> int:
    """NVIDIA GPUs on this machine, as the driver lists them (0 without the driver)."""
    try:
        return len(list(Path("/proc/driver/nvidia/gpus").iterdir()))
    except OSError:
        return 0


def _one_gpu_each(setup: WorkerSetup) -> None:
    """Worker i of a local cluster on a machine with at least as many NVIDIA GPUs as
    workers sees GPU i alone, and JAX does not take most of its memory at start; a
    CUDA_VISIBLE_DEVICES of the user's is kept. (Not run here: no GPU machine.)"""
    workers = setup.local_workers
    if not workers or "CUDA_VISIBLE_DEVICES" in os.environ or _nvidia_gpus() < workers:
        return
    from distributed import get_worker

    try:
        index = int(get_worker().name)
    except (TypeError, ValueError):
        return
    os.environ["CUDA_VISIBLE_DEVICES"] = str(index)
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")


def _worker_cores(worker, workers: int | None) -> list[int] | None:
    """The cores of worker ``worker.name`` (0..workers-1) of a local cluster: the machine's
    cores shared in contiguous, equal groups (None where that cannot be said)."""
    if workers is None or not hasattr(os, "sched_getaffinity"):
        return None
    try:
        index = int(worker.name)
    except (TypeError, ValueError):
        return None
    cores = sorted(os.sched_getaffinity(0))
    per = len(cores) // workers
    if per < 1 or not 0 <= index < workers:
        return None
    return cores[index * per : (index + 1) * per]


def _budget(execution: Execution, worker) -> float | None:
    if execution.memory_budget is not None:
        return execution.memory_budget
    limit = getattr(getattr(worker, "memory_manager", None), "memory_limit", None)
    return None if not limit else WORKER_BUDGET_FRACTION * limit


def _steps_done(store: Store) -> int:
    """Steps of batches the part's checkpoint holds (0 without one)."""
    if not store.exists():
        return 0
    try:
        manifest = store.load_manifest()
    except Exception:  # a broken checkpoint: the run says so
        return 0
    return sum(int(e["t"]) for e in manifest["batches"].values())


def probe(spec: Probe) -> dict:
    """Run first on a worker: what it is (versions, cores, memory limit) and the plan of
    every part on it, so that the client can print it before anything runs."""
    from distributed import get_worker

    import jaxshear
    from jaxshear.runs.planning import plan

    worker = get_worker()
    with _TASK_LOCK:
        _configure_process(spec.setup, _worker_cores(worker, spec.setup.local_workers))
        import jax

        scene = Scene.from_toml_string(spec.scene)
        budget = _budget(spec.execution, worker)
        plans = {}
        for size, start, stop in spec.parts:
            p = plan(
                part_scene(scene, size),
                batch_size=spec.execution.batch_size,
                chunk=spec.execution.chunk,
                samples=(start, stop),
                memory_budget=budget,
            )[0]
            plans[f"N{size}.{start}-{stop}"] = {
                k: p[k] for k in ("batch", "bytes_per_batch", "host_bytes")
            }
        return {
            "jaxshear": jaxshear.__version__,
            "jax": jax.__version__,
            "devices": len(jax.devices()),
            "memory_limit": getattr(getattr(worker, "memory_manager", None), "memory_limit", None),
            "budget": budget,
            "plans": plans,
        }


def run_part(spec: Task) -> dict:
    """A Dask task: run one part (resuming its checkpoint if it has one) and say how."""
    from distributed import Reschedule, get_worker
    from distributed.core import Status

    worker = get_worker()
    with _TASK_LOCK:
        fault_point(f"part_N{spec.size}")  # test hook (kills this process)
        _configure_process(spec.setup, _worker_cores(worker, spec.setup.local_workers))
        from jaxshear.runs.runner import run as run_here

        scene = part_scene(Scene.from_toml_string(spec.scene), spec.size)
        out = Path(spec.path)
        store = Store(out)
        name = Path(out).stem
        last = [0.0]

        def report(done, total):
            now = time.monotonic()
            if done == total or now - last[0] >= REPORT_SECONDS:
                last[0] = now
                worker.log_event(PROGRESS_TOPIC, {"part": name, "done": done, "total": total})

        asked = {"at": 0.0, "set": False}

        def stop():
            """The worker is leaving (its lifetime or the job's walltime), or the client
            asks the run to stop (its stop event, looked at once a second)."""
            if worker.status in (Status.closing_gracefully, Status.closing, Status.closed):
                return True
            now = time.monotonic()
            if spec.setup.stop_event and not asked["set"] and now - asked["at"] >= 1.0:
                from distributed import Event

                asked["at"] = now
                with contextlib.suppress(Exception):
                    asked["set"] = Event(spec.setup.stop_event).is_set()
            return asked["set"]

        t0 = time.perf_counter()
        while True:
            resumed_at = _steps_done(store)  # what this attempt starts from
            try:
                execution = dataclasses.replace(
                    spec.execution, memory_budget=_budget(spec.execution, worker), progress=report
                )
                ds = run_here(
                    scene,
                    output=out,
                    execution=execution,
                    checkpoint=spec.checkpoint,
                    samples=(spec.start, spec.stop),
                    resume=store.exists(),
                    stop=stop,
                )
                break
            except LockHeld:  # the previous attempt is still leaving (a retiring worker)
                if time.perf_counter() - t0 > LOCK_WAIT_SECONDS:
                    raise
                time.sleep(0.5)
        if ds.attrs.get("partial") and not asked["set"]:
            raise Reschedule()  # checkpointed: run it again elsewhere
        return {
            "stopped": bool(ds.attrs.get("partial")),
            "part": name,
            "worker": worker.address,
            "pid": os.getpid(),
            "resumed_at": resumed_at,
            "up_to_date": bool(ds.encoding.get("up_to_date")),
            "seconds": time.perf_counter() - t0,
        }
