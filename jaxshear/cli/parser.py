"""The command line's arguments: the parser of every subcommand, with the types of its
values (sample ranges, memory sizes)."""

from __future__ import annotations

import argparse


def _sample_range(text: str) -> tuple[int, int]:
    start, sep, stop = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return int(start), int(stop)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be START:STOP, got {text!r}") from None


def _memory(text: str) -> float:
    units = {"k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}
    t = text.strip().lower().removesuffix("b").removesuffix("i")
    try:
        if t and t[-1] in units:
            return float(t[:-1]) * units[t[-1]]
        return float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a size like 512M or 8G, got {text!r}") from None


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="jaxshear",
        description="Shear-band ensembles (Torok et al., PRL 84, 3851, 2000) in JAX.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "run",
        help="run a scene (default: the built-in scene)",
        description="Run a scene file (or the built-in default scene) and write its netCDF "
        "result and PNG figures. The run checkpoints beside the output (OUT.ckpt/) every "
        "few minutes and on SIGINT/SIGTERM/SIGHUP, and rewrites OUT with the results so far; "
        "--resume continues it. A finished run leaves only its result (--keep-state keeps "
        "its final state, so that --resume can extend it to a longer scene later); running "
        "a finished scene again does nothing (--force recomputes).",
    )
    r.add_argument("scene", nargs="?", help="scene TOML file (default: built-in scene)")
    r.add_argument("-o", "--output", help="netCDF output path (default: the scene's)")
    r.add_argument(
        "--resume", action="store_true", help="continue from the checkpoint beside the output"
    )
    r.add_argument(
        "--samples",
        type=_sample_range,
        metavar="START:STOP",
        help="run only these samples of every size (join parts with merge)",
    )
    r.add_argument(
        "--checkpoint-minutes",
        type=float,
        default=5.0,
        metavar="M",
        help="checkpoint every M minutes (default 5)",
    )
    r.add_argument(
        "--checkpoint-chunks", type=int, metavar="K", help="also checkpoint every K chunks"
    )
    r.add_argument(
        "--no-checkpoint", action="store_true", help="do not checkpoint (a killed run starts over)"
    )
    r.add_argument(
        "--keep-state",
        action="store_true",
        help="keep the final state of the finished run (OUT.ckpt/), to extend it later with "
        "--resume and a longer scene",
    )
    r.add_argument(
        "--force",
        action="store_true",
        help="recompute, replacing an existing output and checkpoint",
    )
    r.add_argument(
        "--memory-budget",
        type=_memory,
        metavar="SIZE",
        help="memory the run may use, e.g. 2G (default: 80%% of the memory available)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--no-plot", action="store_true", help="do not write the PNG figures")
    r.add_argument("--batch-size", type=int, help="samples per compiled batch")
    r.add_argument("--chunk", type=int, default=256, help="steps per compiled chunk")
    r.add_argument(
        "--devices",
        type=int,
        help="CPU devices to split the samples over (default: one per core; with Dask: per worker)",
    )
    d = r.add_argument_group(
        "more than one process (Dask): the scene's parts (one size, a range of samples "
        "each) run as tasks, then merge into OUT; see docs/distributed.md"
    )
    where = d.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="start a local Dask cluster of N worker processes (the cores shared among them)",
    )
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="use the running Dask scheduler at ADDRESS"
    )
    where.add_argument(
        "--cluster",
        metavar="FILE",
        help="start a SLURM/PBS/SGE/LSF cluster described in FILE (TOML, dask-jobqueue)",
    )
    d.add_argument(
        "--task-samples",
        type=int,
        metavar="K",
        help="samples per task at most (default: each size's samples shared by the workers)",
    )

    pl = sub.add_parser(
        "plot",
        help="figures of a result file",
        description="Log-log figures of the observables against t/N and greyscale snapshot maps.",
    )
    pl.add_argument("result", help="netCDF file written by jaxshear run")
    pl.add_argument("-o", "--output", help="PNG path (default: RESULT with .png)")

    i = sub.add_parser(
        "info",
        help="what is in a result file",
        description="Print the scene, the provenance and the variables.",
    )
    i.add_argument("result", help="netCDF file written by jaxshear run")

    m = sub.add_parser(
        "merge",
        help="join the parts of a run split by samples or by size",
        description="Join part files into one result, identical to a single run of all their "
        "samples and sizes: runs of one scene with --samples START:STOP, or of scenes that "
        "differ in their sizes only (a scene split by size), in any mix. The merged scene is "
        "--scene, else the parts' common scene, else the one of all their sizes in "
        "increasing order.",
    )
    m.add_argument("parts", nargs="+", help="part files")
    m.add_argument("-o", "--output", required=True, help="merged netCDF path")
    m.add_argument("--scene", help="the scene TOML file the merged result is a run of")

    sub.add_parser(
        "scene",
        help="print the built-in default scene as TOML",
        description="Print the built-in default scene as TOML, a starting point for scene files.",
    )

    c = sub.add_parser(
        "cache",
        help="the measured default batches of this machine (show or --clear)",
        description="List the default batches measured on this machine (the first run of a "
        "configuration times at most 4 batches and keeps the fastest: docs/speed.md, 'The "
        "default batch'), kept in $JAXSHEAR_CACHE_DIR, else $XDG_CACHE_HOME/jaxshear, else "
        "~/.cache/jaxshear; --clear forgets them (the next run measures again). "
        "JAXSHEAR_AUTOTUNE=0 or --batch-size skips the measurement.",
    )
    c.add_argument("--clear", action="store_true", help="remove the cached choices")
    return p
