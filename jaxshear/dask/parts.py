"""A scene's parts: each one size and one range of its samples, the unit of work of a
Dask task, and the folder beside the output that holds them (docs/distributed.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from jaxshear.ensemble.options import Checkpointing, Execution
from jaxshear.files.scene import Scene
from jaxshear.runs.planning import RunError

PROGRESS_TOPIC = "jaxshear-progress"
REPORT_SECONDS = 0.5  # a worker reports a part's progress at most this often
CONNECT_SECONDS = 10.0  # how long to try to reach a scheduler
# Dask's nanny kills a worker at 95% of its memory limit (distributed.worker.memory
# .terminate); a part plans with this fraction of the limit.
WORKER_BUDGET_FRACTION = 0.8
# A part rescheduled while its previous attempt still runs on a retiring worker (its
# lifetime, a walltime) finds the part's lock held: it waits, up to this long, for that
# attempt to checkpoint and let go.
LOCK_WAIT_SECONDS = 600.0
IMPORT_CHECK = "__import__('jaxshear.dask.cluster').__version__"


class TaskError(Exception):
    """A part failed on the cluster (its worker died too often, or it raised); the
    finished parts are kept, and running the same command again continues."""


@dataclasses.dataclass(frozen=True)
class Part:
    """One task: samples [start, stop) of one size."""

    size: int
    start: int
    stop: int
    steps: int

    @property
    def name(self) -> str:
        return f"N{self.size}.{self.start}-{self.stop}"

    @property
    def work(self) -> int:
        """Sample-steps (what the progress bar counts)."""
        return (self.stop - self.start) * self.steps


def part_scene(scene: Scene, size: int) -> Scene:
    """The scene of one of ``scene``'s sizes alone (what a part of that size runs)."""
    i = scene.sizes.index(size)
    return scene.replace(
        sizes=(size,),
        samples=(scene.samples[i],),
        steps=None if scene.steps is None else (scene.steps_per_size[i],),
    )


def split(scene: Scene, workers: int, task_samples: int | None = None) -> list[Part]:
    """The parts of a scene, the most costly first (cells x steps x samples): per size,
    ranges of ``task_samples`` samples (default: the size's samples shared evenly by the
    workers, so that every size keeps them all busy)."""
    if task_samples is not None and (isinstance(task_samples, bool) or task_samples < 1):
        raise RunError(f"task_samples must be an integer >= 1, got {task_samples!r}")
    parts = []
    for n, count, steps in zip(scene.sizes, scene.samples, scene.steps_per_size, strict=True):
        per = task_samples or -(-count // max(1, min(workers, count)))
        for a in range(0, count, per):
            parts.append(Part(n, a, min(a + per, count), steps))
    cells = {n: scene.model(n).lattice.length * scene.model(n).lattice.width for n in scene.sizes}
    return sorted(parts, key=lambda p: (-cells[p.size] * p.work, p.size, p.start))


def parts_folder(output: Path) -> Path:
    return output.with_name(output.name + ".parts")


@dataclasses.dataclass(frozen=True)
class WorkerSetup:
    """How a worker process is set up before JAX starts: its CPU device count (None: one
    per core it may use), the workers of a local cluster made for the run (each is then
    pinned to its share of the cores), the folder of the persistent compilation cache, and
    the name of the run's stop event."""

    devices: int | None = None
    local_workers: int | None = None
    compile_cache: str | None = None
    stop_event: str | None = None


@dataclasses.dataclass(frozen=True)
class Task:
    """One part as a Dask task: the scene (TOML), the part (size, samples start..stop, its
    file), how it executes and checkpoints (the run's own Execution, without its progress,
    and Checkpointing), and the worker's setup."""

    scene: str
    execution: Execution
    checkpoint: Checkpointing
    setup: WorkerSetup
    size: int
    start: int
    stop: int
    path: str


@dataclasses.dataclass(frozen=True)
class Probe:
    """The first task on a worker: the scene, its parts (size, start, stop) and the
    settings they will run with, for the plan the client prints before anything runs."""

    scene: str
    execution: Execution
    checkpoint: Checkpointing
    setup: WorkerSetup
    parts: tuple
