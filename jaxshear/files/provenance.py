"""What a result file says about itself: the global attributes of CF-1.8 and ACDD-1.3
(title, summary, keywords, creator, history) and the provenance (versions, the jaxshear
commit, devices, seed, the scene as TOML). The attributes: docs/output-format.md.
"""

from __future__ import annotations

import datetime
import functools
import os
import subprocess
from pathlib import Path

import jax
import jaxlib

from jaxshear._version import __version__
from jaxshear.core import machine, rng
from jaxshear.files.scene import Scene

PAPER = "J. Torok, S. Krishnamurthy, J. Kertesz and S. Roux, Phys. Rev. Lett. 84, 3851 (2000)"
FORMAT_VERSION = 2
CONVENTIONS = "CF-1.8, ACDD-1.3"
KEYWORDS = (
    "shear band, granular materials, strain localization, aging, self-organization, "
    "extremal dynamics, directed polymer in a random medium, minimal path, ensemble "
    "simulation"
)
# ACDD attributes taken from the environment, when set: attribute -> variable
CREATOR_ENV = {
    "creator_name": "JAXSHEAR_CREATOR_NAME",
    "creator_email": "JAXSHEAR_CREATOR_EMAIL",
    "institution": "JAXSHEAR_INSTITUTION",
}


def _short(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 30]}... ({len(text)} characters)"


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


@functools.cache
def git_commit() -> str:
    """Commit of jaxshear's own source tree, with '-dirty' if the package is modified.

    Only the git repository whose top level holds this very package (the folder
    ``jaxshear/`` beside a ``pyproject.toml`` whose project is jaxshear) counts; any other
    installation (a wheel in site-packages, a copy of the package inside another
    project's repository) or a machine without git gives 'unknown'.
    """
    import re
    import tomllib

    package = Path(__file__).resolve().parent.parent  # jaxshear/ (this is files/)
    top = package.parent
    try:
        with open(top / "pyproject.toml", "rb") as f:
            project = tomllib.load(f).get("project")
    except (OSError, tomllib.TOMLDecodeError):
        return "unknown"
    name = project.get("name") if isinstance(project, dict) else None
    if package.name != "jaxshear" or not isinstance(name, str):
        return "unknown"
    if re.sub(r"[-_.]+", "-", name).lower() != "jaxshear":
        return "unknown"
    try:
        found = subprocess.run(
            ["git", "-C", str(top), "rev-parse", "--show-toplevel", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
        toplevel, commit = found.stdout.splitlines()
        if Path(toplevel).resolve() != top or not re.fullmatch(r"[0-9a-f]{40,64}", commit):
            return "unknown"
        dirty = subprocess.run(
            ["git", "-C", str(top), "status", "--porcelain", "--", package.name],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
    except (OSError, subprocess.SubprocessError, ValueError):
        return "unknown"
    return commit + ("-dirty" if dirty.stdout.strip() else "")


def _listing(values) -> str:
    values = [str(v) for v in values]
    return values[0] if len(set(values)) == 1 else ", ".join(values)


def description(scene: Scene) -> dict:
    """The ACDD discovery attributes of a scene's result: title, summary, keywords."""
    if scene.lattice == "hierarchical":
        geometry = (
            f"hierarchical (diamond) lattice with {scene.branches} branches of "
            f"{scene.segments} bonds, bond disorder"
        )
    else:
        geometry = f"{scene.lattice} lattice, {scene.disorder} disorder"
    law = "" if scene.refresh.name == "uniform" else f", refresh law {scene.refresh.name}"
    if scene.initial.name != "uniform":
        law += f", initial law {scene.initial.name}"
    if scene.refresh_width:
        law += (
            f", a refresh zone of {scene.refresh_width} sites on either side of the band "
            "in each column"
        )
    return {
        "title": f"jaxshear shear-band ensemble: scene {scene.name!r}",
        "summary": (
            "Ensemble simulation of the shear-band model of Torok, Krishnamurthy, Kertesz "
            f"and Roux (PRL 84, 3851, 2000): {geometry}{law}, "
            f"{'minimal' if scene.objective == 'min' else 'maximal'} paths, "
            f"{scene.arithmetic} arithmetic with {scene.arithmetic_mode.bits} bits; "
            f"sizes N = {_listing(scene.sizes)} with {_listing(scene.samples)} samples, "
            f"run for {_listing(scene.steps_per_size)} steps. Ensemble means, standard "
            "errors and per-sample values of "
            f"{', '.join(scene.observables)} on each size's recording grid, at each step "
            "and averaged over the steps since the previous one."
        ),
        "keywords": KEYWORDS,
    }


def creator() -> dict:
    """creator_name, creator_email and institution from the environment, where set."""
    out = {}
    for attr, var in CREATOR_ENV.items():
        value = os.environ.get(var, "").strip()
        if value:
            if any(ord(c) < 32 for c in value):
                raise ValueError(f"{var} must be one line of printable text, got {_short(value)}")
            out[attr] = value
    return out


def bits_depend_on(scene: Scene) -> str:
    """What the bits of a scene's data depend on besides its scene (the reproducibility
    contract, docs/randomness.md): "seed and sample only" for integer and min-plus
    arithmetic; the jaxlib version and the ISA level XLA compiles for (:func:`machine
    .xla_cpu_isa`, recorded beside it) where the step evaluates float exp and log."""
    model = scene.model(scene.sizes[0])
    paths = model.transcendentals
    if model.isa_dependent:
        return (
            "seed, sample, the jaxlib version and the ISA level XLA compiles for "
            f"(xla_cpu_isa): {'; '.join(paths)}"
        )
    if paths:
        return (
            f"seed and sample ({'; '.join(paths)}: the same bits on every ISA measured, "
            "not guaranteed by XLA)"
        )
    return "seed and sample only (integer and min-plus arithmetic)"


MACHINE_ATTRS = ("jaxlib_version", "xla_cpu_isa", "cpu_model")  # a merge lists its parts'


def provenance(scene: Scene) -> dict:
    """Global attributes: CF and ACDD conventions and what produced the result."""
    created = _now()
    attrs = {
        "Conventions": CONVENTIONS,
        **description(scene),
        "date_created": created,
        "product_version": __version__,
        **creator(),
        "source": f"jaxshear {__version__} (JAX {jax.__version__})",
        "history": f"{created}: jaxshear run of scene {scene.name!r}",
        "references": PAPER,
        "comment": (
            "t counts band refreshes; observables at t are measured on the band of "
            "the field after t refreshes, before its refresh"
        ),
        "jaxshear_version": __version__,
        "jaxshear_format_version": FORMAT_VERSION,
        "git_commit": git_commit(),
        "jax_version": jax.__version__,
        "jaxlib_version": jaxlib.__version__,
        "backend": jax.default_backend(),
        "xla_cpu_isa": machine.xla_cpu_isa(),
        "cpu_model": machine.cpu_model(),
        "bits_depend_on": bits_depend_on(scene),
        "device_count": jax.device_count(),
        "prng_impl": rng.PRNG_IMPL,
        "seed": str(scene.seed),
        "scene": scene.to_toml(),
        "created": created,
        "partial": 0,
    }
    return attrs
