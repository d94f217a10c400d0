"""Command line: ``jaxshear run | plot | info | merge | scene`` (thin callers of the library)."""

from __future__ import annotations

import os
import re
import signal
import sys
import tomllib
from pathlib import Path

from jaxshear.cli.parser import _parser

EXIT_BAD_INPUT = 2
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}


class BadInput(Exception):
    """An error in what the user gave; printed as one line, exit status 2."""


def _load_scene(path: str | None):
    from jaxshear.files.scene import Scene, default_scene
    from jaxshear.files.tables import SceneError

    try:
        return default_scene() if path is None else Scene.from_toml(path)
    except (SceneError, OSError, tomllib.TOMLDecodeError) as e:
        raise BadInput(str(e)) from None


def _open(path: str):
    from jaxshear.files.netcdf import open_result

    try:
        return open_result(path)
    except (OSError, ValueError) as e:
        raise BadInput(str(e)) from None


class _StopOnSignal:
    """SIGINT/SIGTERM/SIGHUP ask the run to checkpoint and stop at the next chunk boundary."""

    def __init__(self):
        self.signum = None

    def __enter__(self):
        self.old = {s: signal.signal(s, self._handle) for s in EXIT_SIGNAL}
        return self

    def _handle(self, signum, frame):
        if self.signum is not None:  # a second signal: stop now
            raise KeyboardInterrupt
        self.signum = signum
        print(
            f"jaxshear: {signal.Signals(signum).name}: checkpointing and stopping...",
            file=sys.stderr,
        )

    def __call__(self) -> bool:
        return self.signum is not None

    def __exit__(self, *exc):
        for s, h in self.old.items():
            signal.signal(s, h)


def _dask_client(args):
    """(client, cluster or None, the local workers or None, CPU devices per worker, the
    workers to split the samples for or None)."""
    from jaxshear.runs.planning import RunError

    if args.workers is not None:
        from jaxshear.dask.cluster import local_cluster

        cluster, client = local_cluster(args.workers)
        return client, cluster, args.workers, args.devices, args.workers
    if args.scheduler is not None:
        from jaxshear.dask.cluster import connect

        return connect(args.scheduler), None, None, args.devices, None
    from jaxshear.dask.jobqueue import ClusterFileError, ClusterSpec

    try:
        spec = ClusterSpec.from_toml(args.cluster)
        cluster = spec.make()
    except ClusterFileError as e:
        raise BadInput(str(e)) from None
    except (ImportError, ValueError, TypeError) as e:
        raise RunError(f"cluster file {args.cluster!r}: {e}") from None
    spec.start(cluster)
    from distributed import Client

    client = Client(cluster, set_as_default=False)
    return client, cluster, None, args.devices or spec.cores, spec.workers


def _cmd_run_dask(args, scene, out) -> int:
    from jaxshear.dask.cluster import Stopped, TaskError, run_on_dask
    from jaxshear.files.checkpoint import CheckpointError
    from jaxshear.runs.planning import RunError

    for flag, given in (
        ("--samples", args.samples),
        ("--keep-state", args.keep_state),
        ("--no-checkpoint", args.no_checkpoint),
    ):
        if given:
            raise BadInput(
                f"{flag} does not apply to a run on Dask (--workers, --scheduler, --cluster)"
            )
    if args.task_samples is not None and args.task_samples < 1:
        raise BadInput(f"--task-samples must be >= 1, got {args.task_samples}")
    if args.workers is not None and args.workers < 1:
        raise BadInput(f"--workers must be >= 1, got {args.workers}")
    import logging

    import distributed  # noqa: F401  (its logging set up first, then changed below)

    # the client's own report of a lost scheduler is a traceback; the run says it in a line
    logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
    client = cluster = None
    with _StopOnSignal() as stop:
        try:
            client, cluster, local, devices, workers = _dask_client(args)
            ds = run_on_dask(
                scene,
                client,
                output=out,
                execution=_execution(args),
                checkpoint=_checkpointing(args),
                task_samples=args.task_samples,
                devices=devices,
                local_workers=local,
                workers=workers,
                log=None if args.quiet else lambda m: print(m, file=sys.stderr),
                force=args.force,
                stop=stop,
            )
        except (RunError, CheckpointError) as e:
            raise BadInput(str(e)) from None
        except TaskError as e:
            print(f"jaxshear: error: {e}", file=sys.stderr)
            return 1
        except Stopped as e:
            print(f"jaxshear: {e}", file=sys.stderr)
            return EXIT_SIGNAL.get(stop.signum, 1)
        finally:
            _close_quietly(client, cluster)
    return _after_run(args, ds, out)


def _close_quietly(client, cluster) -> None:
    import contextlib
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)  # workers leaving: expected
    for thing in (client, cluster):
        if thing is not None:
            with contextlib.suppress(Exception):
                thing.close()


def _execution(args):
    """The run's Execution from the command line (a bar on stderr unless --quiet)."""
    from jaxshear.ensemble.options import Execution

    return Execution(
        batch_size=args.batch_size,
        chunk=args.chunk if args.chunk is not None else Execution.chunk,
        memory_budget=args.memory_budget,
        progress=False if args.quiet else None,
    )


def _checkpointing(args):
    from jaxshear.ensemble.options import Checkpointing

    return Checkpointing(every_chunks=args.checkpoint_chunks, every_minutes=args.checkpoint_minutes)


def cmd_run(args) -> int:
    scene = _load_scene(args.scene)
    for name in ("batch_size", "chunk", "checkpoint_chunks"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise BadInput(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    if args.checkpoint_minutes <= 0:
        raise BadInput(f"--checkpoint-minutes must be > 0, got {args.checkpoint_minutes}")
    if args.workers is not None or args.scheduler is not None or args.cluster is not None:
        return _cmd_run_dask(args, scene, Path(args.output) if args.output else scene.output_path)
    if args.task_samples is not None:
        raise BadInput("--task-samples applies with --workers, --scheduler or --cluster only")
    from jaxshear.files.checkpoint import CheckpointError
    from jaxshear.runs.runner import RunError, run

    out = Path(args.output) if args.output else scene.output_path
    if args.no_checkpoint and (args.keep_state or args.resume):
        raise BadInput("--no-checkpoint excludes --keep-state and --resume (both need checkpoints)")
    checkpoint = False if args.no_checkpoint else _checkpointing(args)
    with _StopOnSignal() as stop:
        try:
            ds = run(
                scene,
                output=out,
                execution=_execution(args),
                checkpoint=checkpoint,
                resume=args.resume,
                samples=args.samples,
                stop=stop,
                log=None if args.quiet else lambda m: print(m, file=sys.stderr),
                keep_state=args.keep_state,
                force=args.force,
            )
        except (RunError, CheckpointError) as e:
            raise BadInput(str(e)) from None
    if ds.attrs.get("partial"):
        print(
            f"stopped at step {ds.attrs.get('step_reached')} of size "
            f"{ds.attrs.get('size_reached')}; partial results in {out}; continue with "
            f"--resume",
            file=sys.stderr,
        )
        return EXIT_SIGNAL.get(stop.signum, 1)
    return _after_run(args, ds, out)


def _after_run(args, ds, out) -> int:
    if ds.encoding.get("up_to_date"):
        if args.quiet:  # the run said so in its log otherwise
            print(f"{out} is up to date: nothing to run (--force recomputes)")
        return 0
    print(f"wrote {out}")
    if not args.no_plot:
        _write_figures(ds, out.with_suffix(".png"))
    return 0


def _write_figures(ds, png: Path) -> None:
    """The figures of a result: observables (PNG), snapshots and the two-time panels
    (PNG-snapshots, PNG-aging) where the result has them."""
    from jaxshear.files.plots import panels, plot_aging, plot_observables, plot_snapshots

    if panels(ds, "observables"):
        print(f"wrote {plot_observables(ds, png)}")
    for suffix, plot in (("-snapshots", plot_snapshots), ("-aging", plot_aging)):
        made = plot(ds, png.with_name(png.stem + suffix + ".png"))
        if made is not None:
            print(f"wrote {made}")


def cmd_plot(args) -> int:
    ds = _open(args.result)
    png = Path(args.output) if args.output else Path(args.result).with_suffix(".png")
    _write_figures(ds, png)
    return 0


def cmd_info(args) -> int:
    ds = _open(args.result)
    a = ds.attrs
    print(f"{args.result}: {a.get('title', '')}")
    print(
        f"  created {a.get('created')} by {a.get('source')}, git {a.get('git_commit')}, "
        f"backend {a.get('backend')}, PRNG {a.get('prng_impl')}, seed {a.get('seed')}"
    )
    if a.get("partial"):
        print(f"  PARTIAL result: size {a.get('size_reached')} at step {a.get('step_reached')}")
    if "sample_range" in a:
        print(f"  part of a split run: samples {a['sample_range']}")
    for n, s, st in zip(ds["size"].values, ds["n_samples"].values, ds["steps"].values, strict=True):
        print(f"  size N = {n}: {s} samples, {st} steps (t/N up to {st / n:g})")
    print("  variables:")
    for v in ds.data_vars:
        da = ds[v]
        print(
            f"    {v} {tuple(da.dims)}: {da.attrs.get('long_name', '')} "
            f"[{da.attrs.get('units', '')}]"
        )
    print("  scene:")
    for line in a["scene"].splitlines():
        print(f"    {line}")
    return 0


def cmd_merge(args) -> int:
    from jaxshear.runs.merging import merge
    from jaxshear.runs.runner import RunError

    scene = None if args.scene is None else _load_scene(args.scene)
    for p in args.parts:
        _open(p)  # one-line errors for missing or foreign files
    try:
        merge(args.parts, output=args.output, scene=scene)
    except RunError as e:
        raise BadInput(str(e)) from None
    print(f"wrote {args.output}")
    return 0


def cmd_cache(args) -> int:
    from jaxshear.ensemble import autotune

    path = autotune.cache_file()
    if args.clear:
        gone = autotune.clear_cache()
        print(f"{'removed' if gone else 'no cache at'} {path}")
        return 0
    entries = autotune.read_cache()
    print(f"{path}: {len(entries)} measured configuration(s)")
    for entry in sorted(entries.values(), key=lambda e: e.get("measured", "")):
        m = entry["model"]
        lat = re.search(r"kind='(\w+)', disorder='(\w+)', length=(\d+)", m)
        mode = re.search(r"mode='(\w+)'", m)
        temp = re.search(r"temperature=([\d.e+-]+)\)", m)
        what = " ".join(lat.groups()) if lat else m[:60]
        what += f" {mode.group(1)}" if mode else ""
        what += f" T={temp.group(1)}" if temp and float(temp.group(1)) else ""
        print(
            f"  {entry['measured']}  {what}, chunk {entry['chunk']}, {entry['devices']}: "
            f"{entry['per_device']} per device (the L2 rule: {entry['rule_per_device']})"
        )
    return 0


def cmd_scene(args) -> int:
    from jaxshear.files.scene import default_scene

    sys.stdout.write(default_scene().to_toml())
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if getattr(args, "devices", None) is not None and args.devices < 1:
        print(f"jaxshear: error: --devices must be >= 1, got {args.devices}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.command == "run":
        from jaxshear.core.devices import use_cpu_cores

        try:  # every core by default: one CPU device per core, before JAX starts
            use_cpu_cores(args.devices)
        except RuntimeError as e:  # JAX already running (e.g. main() called in-process)
            if args.devices is not None:
                print(f"jaxshear: warning: {e}", file=sys.stderr)
    handler = {
        "run": cmd_run,
        "plot": cmd_plot,
        "info": cmd_info,
        "merge": cmd_merge,
        "scene": cmd_scene,
        "cache": cmd_cache,
    }
    try:
        return handler[args.command](args)
    except BadInput as e:
        print(f"jaxshear: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("jaxshear: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `jaxshear info x.nc | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as e:  # a full disk, a read-only folder: say so in one line
        print(
            f"jaxshear: error: {e.strerror or e} ({e.filename or ''})".rstrip(" ()"),
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
