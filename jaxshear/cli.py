"""Command line: ``jaxshear run | plot | info | scene`` (thin callers of the library)."""

from __future__ import annotations

import argparse
import os
import sys
import tomllib
from pathlib import Path

EXIT_BAD_INPUT = 2


class BadInput(Exception):
    """An error in what the user gave; printed as one line, exit status 2."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="jaxshear",
        description="Shear-band ensembles (Torok et al., PRL 84, 3851, 2000) in JAX.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "run",
        help="run a scene (default: the built-in scene)",
        description="Run a scene file (or the built-in default scene) and "
        "write its netCDF result and a PNG figure.",
    )
    r.add_argument("scene", nargs="?", help="scene TOML file (default: built-in scene)")
    r.add_argument("-o", "--output", help="netCDF output path (default: the scene's)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--no-plot", action="store_true", help="do not write the PNG figures")
    r.add_argument("--batch-size", type=int, help="samples per compiled batch")
    r.add_argument("--chunk", type=int, default=256, help="steps per compiled chunk")
    r.add_argument(
        "--devices", type=int, help="CPU devices to split the samples over (default: one per core)"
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

    s = sub.add_parser(
        "scene",
        help="print the built-in default scene as TOML",
        description="Print the built-in default scene as TOML, a starting point for scene files.",
    )
    del s
    return p


def _load_scene(path: str | None):
    from jaxshear.scene import SceneError, default_scene

    try:
        from jaxshear.scene import Scene

        return default_scene() if path is None else Scene.from_toml(path)
    except (SceneError, OSError, tomllib.TOMLDecodeError) as e:
        raise BadInput(str(e)) from None


def _open(path: str):
    from jaxshear.io import open_result

    try:
        return open_result(path)
    except (OSError, ValueError) as e:
        raise BadInput(str(e)) from None


def cmd_run(args) -> int:
    scene = _load_scene(args.scene)
    for name in ("batch_size", "chunk"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise BadInput(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    from jaxshear.plots import plot_observables, plot_snapshots
    from jaxshear.runner import run

    out = Path(args.output) if args.output else scene.output_path
    ds = run(
        scene,
        output=out,
        batch_size=args.batch_size,
        chunk=args.chunk,
        progress=False if args.quiet else None,
    )
    print(f"wrote {out}")
    if not args.no_plot:
        print(f"wrote {plot_observables(ds, out.with_suffix('.png'))}")
        snap = plot_snapshots(ds, out.with_name(out.stem + "-snapshots.png"))
        if snap is not None:
            print(f"wrote {snap}")
    return 0


def cmd_plot(args) -> int:
    from jaxshear.plots import plot_observables, plot_snapshots

    ds = _open(args.result)
    png = Path(args.output) if args.output else Path(args.result).with_suffix(".png")
    print(f"wrote {plot_observables(ds, png)}")
    snap = plot_snapshots(ds, png.with_name(png.stem + "-snapshots.png"))
    if snap is not None:
        print(f"wrote {snap}")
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
        print(f"  PARTIAL result, up to step {a.get('step_reached')}")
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


def cmd_scene(args) -> int:
    from jaxshear.scene import default_scene

    sys.stdout.write(default_scene().to_toml())
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if getattr(args, "devices", None) is not None and args.devices < 1:
        print(f"jaxshear: error: --devices must be >= 1, got {args.devices}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.command == "run":
        from jaxshear.devices import use_cpu_cores

        try:  # every core by default: one CPU device per core, before JAX starts
            use_cpu_cores(args.devices)
        except RuntimeError as e:  # JAX already running (e.g. main() called in-process)
            if args.devices is not None:
                print(f"jaxshear: warning: {e}", file=sys.stderr)
    handler = {"run": cmd_run, "plot": cmd_plot, "info": cmd_info, "scene": cmd_scene}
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


if __name__ == "__main__":
    sys.exit(main())
