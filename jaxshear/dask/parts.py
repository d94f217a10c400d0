"""A scene's parts: each one size and one range of its samples, the unit of work of a
Dask task, and the folder beside the output that holds them (docs/distributed.md)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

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
