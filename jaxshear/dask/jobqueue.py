"""Cluster files: a batch-scheduler cluster (SLURM, PBS, SGE, LSF) for
:func:`jaxshear.dask.cluster.run_on_dask`, described in a TOML file of its own (not part of the
scene, so that a scene's identity does not depend on where it runs) and started with
dask-jobqueue. Every job is one Dask worker holding all the job's cores (jaxshear spreads a
part's samples over them itself), running one task at a time. Every key: docs/distributed.md.

```toml
kind = "slurm"            # slurm, pbs, sge or lsf
cores = 32                # per job (one worker per job)
memory = "120GB"          # per job
walltime = "04:00:00"
jobs = 4                  # or an [adapt] table
queue = "normal"
account = "myproject"
job_extra_directives = ["--constraint=cpu"]
job_script_prologue = ["source ~/venvs/jaxshear/bin/activate"]
```
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from pathlib import Path

KINDS = {
    "slurm": "SLURMCluster",
    "pbs": "PBSCluster",
    "sge": "SGECluster",
    "lsf": "LSFCluster",
}
REQUIRED = ("kind", "cores", "memory", "walltime")
LIFETIME_MARGIN_S = 300  # a worker retires this long before its job's walltime ends


class ClusterFileError(ValueError):
    """A cluster file that cannot be used (one line: the field, the value and the rule)."""


def _fail(field, rule, value):
    raise ClusterFileError(f"cluster file: {field} {rule}, got {value!r}")


def _walltime_seconds(text: str) -> int:
    """[[D-]HH:]MM:SS or HH:MM as SLURM and PBS write it, in seconds."""
    m = re.fullmatch(r"(?:(\d+)-)?(\d+):(\d{2})(?::(\d{2}))?", text.strip())
    if not m:
        _fail("walltime", "must be HH:MM:SS (or D-HH:MM:SS, or HH:MM)", text)
    days, a, b, c = m.groups()
    h, mi, s = (int(a), int(b), int(c)) if c is not None else (int(a), int(b), 0)
    return ((int(days or 0) * 24 + h) * 60 + mi) * 60 + s


@dataclasses.dataclass(frozen=True)
class ClusterSpec:
    """A validated cluster file."""

    kind: str
    cores: int
    memory: str
    walltime: str
    jobs: int = 1
    queue: str | None = None
    account: str | None = None
    job_extra_directives: tuple[str, ...] = ()
    job_script_prologue: tuple[str, ...] = ()
    python: str | None = None
    local_directory: str | None = None
    log_directory: str | None = None
    interface: str | None = None
    gpu: bool = False
    adapt_minimum: int | None = None
    adapt_maximum: int | None = None

    @classmethod
    def from_dict(cls, data: dict) -> ClusterSpec:
        known = [f.name for f in dataclasses.fields(cls) if not f.name.startswith("adapt_")]
        known.append("adapt")
        for key in data:
            if key not in known:
                raise ClusterFileError(
                    f"cluster file: unknown key {key!r} (known: {', '.join(known)})"
                )
        for key in REQUIRED:
            if key not in data:
                raise ClusterFileError(
                    f"cluster file: {key} is missing (required: {', '.join(REQUIRED)})"
                )
        kw = dict(data)
        kind = kw["kind"]
        if kind not in KINDS:
            _fail("kind", f"must be one of {', '.join(KINDS)}", kind)
        for key in ("cores", "jobs"):
            if key in kw and (
                isinstance(kw[key], bool) or not isinstance(kw[key], int) or kw[key] < 1
            ):
                _fail(key, "must be an integer >= 1", kw[key])
        for key in (
            "memory",
            "walltime",
            "queue",
            "account",
            "python",
            "local_directory",
            "log_directory",
            "interface",
        ):
            if key in kw and not (isinstance(kw[key], str) and kw[key].strip()):
                _fail(key, "must be a non-empty string", kw[key])
        if not re.fullmatch(r"\s*\d+(\.\d+)?\s*[KMGTP]?i?B\s*", kw["memory"], re.IGNORECASE):
            _fail("memory", "must be a size such as 64GB or 500MB", kw["memory"])
        _walltime_seconds(kw["walltime"])
        for key in ("job_extra_directives", "job_script_prologue"):
            if key in kw:
                v = kw[key]
                if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                    _fail(key, "must be a list of strings", v)
                kw[key] = tuple(v)
        if "gpu" in kw and not isinstance(kw["gpu"], bool):
            _fail("gpu", "must be true or false", kw["gpu"])
        adapt = kw.pop("adapt", None)
        if adapt is not None:
            if not isinstance(adapt, dict):
                _fail("adapt", "must be a table with minimum and maximum", adapt)
            for key in adapt:
                if key not in ("minimum", "maximum"):
                    raise ClusterFileError(
                        f"cluster file: unknown key adapt.{key} (known: minimum, maximum)"
                    )
            lo, hi = adapt.get("minimum", 0), adapt.get("maximum")
            for key, v in (("adapt.minimum", lo), ("adapt.maximum", hi)):
                if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                    _fail(key, "must be an integer >= 0", v)
            if hi < max(lo, 1):
                _fail("adapt.maximum", f"must be >= 1 and >= adapt.minimum ({lo})", hi)
            if "jobs" in kw:
                raise ClusterFileError("cluster file: give jobs or an [adapt] table, not both")
            kw["adapt_minimum"], kw["adapt_maximum"] = lo, hi
        return cls(**kw)

    @classmethod
    def from_toml(cls, path) -> ClusterSpec:
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise ClusterFileError(f"cluster file {str(path)!r} does not exist") from None
        except (OSError, UnicodeDecodeError) as e:
            raise ClusterFileError(f"cluster file {str(path)!r} cannot be read ({e})") from None
        except tomllib.TOMLDecodeError as e:
            raise ClusterFileError(f"cluster file {str(path)!r} is not valid TOML: {e}") from None
        return cls.from_dict(data)

    @property
    def workers(self) -> int:
        """Workers (jobs) to plan the parts for."""
        return self.adapt_maximum if self.adapt_maximum is not None else self.jobs

    def worker_args(self) -> list[str]:
        """One task thread per worker (the job's cores go to JAX), and retirement before
        the walltime, so that a running part checkpoints and is rescheduled."""
        args = ["--nthreads", "1"]
        seconds = _walltime_seconds(self.walltime)
        if seconds > 2 * LIFETIME_MARGIN_S:
            args += ["--lifetime", f"{seconds - LIFETIME_MARGIN_S}s"]
        return args

    def prologue(self) -> list[str]:
        lines = list(self.job_script_prologue)
        if self.gpu:  # each job's worker sees its own card: do not take most of it at start
            lines.append("export XLA_PYTHON_CLIENT_PREALLOCATE=false")
        return lines

    def make(self):
        """The dask-jobqueue cluster (no job is submitted until it is scaled)."""
        import dask_jobqueue

        kwargs = {
            "cores": self.cores,
            "processes": 1,
            "memory": self.memory,
            "walltime": self.walltime,
            "job_extra_directives": list(self.job_extra_directives),
            "job_script_prologue": self.prologue(),
            "worker_extra_args": self.worker_args(),
            "scheduler_options": {"dashboard_address": ":0"},
        }
        for key in ("queue", "account", "python", "local_directory", "log_directory", "interface"):
            if getattr(self, key) is not None:
                kwargs[key] = getattr(self, key)
        if self.kind == "sge" and "account" in kwargs:
            kwargs["project"] = kwargs.pop("account")
        if self.kind == "lsf" and "account" in kwargs:
            kwargs["project"] = kwargs.pop("account")
        return getattr(dask_jobqueue, KINDS[self.kind])(**kwargs)

    def start(self, cluster) -> None:
        if self.adapt_maximum is not None:
            cluster.adapt(minimum=self.adapt_minimum, maximum=self.adapt_maximum)
        else:
            cluster.scale(jobs=self.jobs)
