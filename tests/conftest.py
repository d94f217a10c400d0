"""Shared fixtures and helpers of the tests (import them with ``from conftest import ...``):
the tiny scene, the lattice variants, bitwise comparisons of results, a stop callback,
and jaxshear processes that share the suite's compilation cache."""

import atexit
import os
import shutil
import subprocess
import sys
import tempfile
import zlib

# XLA's CPU backend without LLVM's optimisations: kernels compile in about half the time
# (the suite's time is mostly compiling small kernels; on a 2-core AMD EPYC four of its
# files took 84 s instead of 132 s). Integer and min-plus arithmetic give the same bits
# at every optimisation level, and T > 0 checks compare runs of one process, so the
# suite's own process and the processes it starts compile so; the checks of what users
# run compile with XLA's defaults (USER_XLA_FLAGS) in processes of their own:
# tests/test_devices.py (which also compares the defaults' bits with this process's) and
# tests/test_portability.py. An optimisation level set in XLA_FLAGS is kept, and
# JAXSHEAR_TEST_OPTIMISED=1 keeps XLA's default (a pytest run of what users compile).
QUICK_COMPILE = "--xla_backend_optimization_level=0"
USER_XLA_FLAGS = os.environ.get("XLA_FLAGS", "")
OPTIMISED = os.environ.get("JAXSHEAR_TEST_OPTIMISED", "") == "1"
if "xla_backend_optimization_level" not in USER_XLA_FLAGS and not OPTIMISED:
    os.environ["XLA_FLAGS"] = f"{USER_XLA_FLAGS} {QUICK_COMPILE}".strip()

# The suite's runs keep the L2 rule's default batch (tests count compilations; the
# autotuner's own tests turn it on) and never touch the user's cache folder; the
# processes the tests start inherit both.
os.environ["JAXSHEAR_AUTOTUNE"] = "0"
os.environ["JAXSHEAR_CACHE_DIR"] = tempfile.mkdtemp(prefix="jaxshear-tests-machine-cache-")
atexit.register(shutil.rmtree, os.environ["JAXSHEAR_CACHE_DIR"], ignore_errors=True)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import reference as ref  # noqa: E402
import xarray as xr  # noqa: E402

import jaxshear  # noqa: E402

TINY_SCENE = """\
name = "tiny"
lattice = "tilted"
disorder = "site"
sizes = [8, 12]
samples = [3, 2]
seed = 4
t_over_N = 4.0

[grid]
linear_until = 5
points_per_decade = 5

[snapshots]
t_over_N = [1.0, 4.0]
samples = [1]
"""

# every lattice and disorder of the transfer-matrix lattices
VARIANTS = [(lat, dis) for lat in ("square", "tilted") for dis in ("site", "bond")]


def some_variants(*keep):
    """VARIANTS for a parametrize, those not in ``keep`` marked extended: the default
    suite checks ``keep``, .ci/run's extended pass every other lattice and disorder."""
    return [v if v in keep else pytest.param(*v, marks=pytest.mark.extended) for v in VARIANTS]


# attributes that describe when and where a run was made, not its results
TIMESTAMPS = {"created", "date_created", "history", "source", "git_commit", "device_count"}


@pytest.fixture(scope="session")
def tiny_scene():
    return jaxshear.Scene.from_toml_string(TINY_SCENE)


@pytest.fixture(scope="session")
def tiny_result(tiny_scene):
    return jaxshear.run(tiny_scene, write=False)


def seed_of(*names) -> int:
    """A seed fixed by the names (the same in every process, unlike hash())."""
    return zlib.crc32("/".join(map(str, names)).encode())


def field_shape(lattice, disorder, length, width):
    """The public field shape: (L, W) for site disorder, (L - 1, W, S) for bonds."""
    return (length, width) if disorder == "site" else (length - 1, width, len(ref.STEPS[lattice]))


def assert_same_dataset(a: xr.Dataset, b: xr.Dataset, attrs=True):
    """Data variables and coordinates bitwise equal, and (attrs=True) the global
    attributes apart from TIMESTAMPS."""
    xr.testing.assert_equal(a, b)
    for name in a.variables:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    if attrs:
        for k in (set(a.attrs) | set(b.attrs)) - TIMESTAMPS:
            assert a.attrs.get(k) == b.attrs.get(k), k


def assert_same_simulation(a, b):
    """Two jaxshear.simulate results bitwise equal: grid, samples, values, windows and
    their statistics, final levels and snapshots."""
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.samples, b.samples)
    for name in a.values:
        np.testing.assert_array_equal(a.values[name], b.values[name])
        np.testing.assert_array_equal(a.window[name], b.window[name])
        np.testing.assert_array_equal(a.mean(name), b.mean(name))
        np.testing.assert_array_equal(a.sem(name, window=True), b.sem(name, window=True))
    np.testing.assert_array_equal(a.final_levels, b.final_levels)
    np.testing.assert_array_equal(a.snapshots, b.snapshots)


class StopAfter:
    """A run's stop callback: False for the first n polls, True from then on."""

    def __init__(self, n):
        self.n = n

    def __call__(self):
        self.n -= 1
        return self.n < 0


_SESSION_CACHE = []


def subprocess_env(**changes) -> dict:
    """The environment (with ``changes``) of the Python processes the tests start: they
    share their compiled kernels on disk, every kernel however quick to compile, in the
    cache of JAX_COMPILATION_CACHE_DIR (.ci/run sets it), else in one of this session,
    and compile them unoptimised, as the suite's own process (:data:`QUICK_COMPILE`,
    unless XLA_FLAGS sets a level). A process given XLA_FLAGS in ``changes`` gets those
    instead. The tests' own process keeps JAX's default caching rule (tests count its
    compilations)."""
    env = dict(os.environ)
    if not env.get("JAX_COMPILATION_CACHE_DIR"):
        if not _SESSION_CACHE:
            folder = tempfile.mkdtemp(prefix="jaxshear-tests-cache-")
            atexit.register(shutil.rmtree, folder, ignore_errors=True)
            _SESSION_CACHE.append(folder)
        env["JAX_COMPILATION_CACHE_DIR"] = _SESSION_CACHE[0]
    env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    if "xla_backend_optimization_level" not in env.get("XLA_FLAGS", ""):
        env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} {QUICK_COMPILE}".strip()
    return {**env, **changes}


def python(*args, cwd=None, timeout=300, **changes) -> subprocess.CompletedProcess:
    """``python ARGS`` run to its end in :func:`subprocess_env`, its output captured."""
    return subprocess.run(
        [sys.executable, *map(str, args)],
        cwd=cwd,
        env=subprocess_env(**changes),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def jaxshear_process(*args, cwd, **changes) -> subprocess.Popen:
    """``python -m jaxshear ARGS`` started in cwd in :func:`subprocess_env`, its output
    piped (text)."""
    return subprocess.Popen(
        [sys.executable, "-m", "jaxshear", *map(str, args)],
        cwd=cwd,
        env=subprocess_env(**changes),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def pytest_terminal_summary(terminalreporter):
    """How each committed result compared with its rerun (tests/test_committed_results.py):
    bit for bit, or, for a T > 0 file made on another ISA level or jaxlib, bit for bit up
    to where the trajectories part and statistically after."""
    lines = [
        value
        for report in terminalreporter.stats.get("passed", [])
        for key, value in getattr(report, "user_properties", ())
        if key == "committed_result"
    ]
    if lines:
        terminalreporter.section("committed results: how the reruns compared")
        for line in sorted(lines):
            terminalreporter.write_line(line)


# Modules whose checks spend their time running kernels rather than compiling them: the
# suite's unoptimised kernels run them slower than it saves (the committed results'
# reruns: 31 s against 67 s; the Tracy-Widom statistics: 16 s against 37 s). They run
# in a process of their own with XLA's default optimisation (tests/test_optimised.py),
# which also makes the committed results' T > 0 check bitwise where the ISA matches.
OPTIMISED_MODULES = ("test_committed_results.py", "test_kpz.py")


def pytest_collection_modifyitems(config, items):
    if OPTIMISED:
        return
    skip = pytest.mark.skip(reason="run with XLA's default optimisation by tests/test_optimised.py")
    for item in items:
        if item.path.name in OPTIMISED_MODULES and not item.name.startswith(
            "test_the_comparison_refuses"
        ):
            item.add_marker(skip)


RECORD_FIELDS = ("linear_until", "points_per_decade", "snapshot_steps", "snapshot_samples")
EXECUTION_FIELDS = ("batch_size", "chunk", "devices", "memory_budget", "progress")
RUN_FIELDS = ("samples", "steps", "seed", "initial_field", "first_sample", "record", "execution")


def simulate_kw(lattice, disorder="site", size=None, **kw):
    """jaxshear.simulate of the model jaxshear.model builds from the model's keywords, with
    the Record's (``final`` also as ``return_final``) and the Execution's keywords sorted
    into their objects: a short form for tests that vary a few settings at a time."""
    record = {k: kw.pop(k) for k in list(kw) if k in RECORD_FIELDS}
    if "return_final" in kw:
        record["final"] = kw.pop("return_final")
    execution = {k: kw.pop(k) for k in list(kw) if k in EXECUTION_FIELDS}
    runs = {k: kw.pop(k) for k in list(kw) if k in RUN_FIELDS}
    if record:
        runs["record"] = jaxshear.Record(**record)
    if execution:
        runs["execution"] = jaxshear.Execution(**execution)
    return jaxshear.simulate(jaxshear.model(lattice, disorder, size, **kw), **runs)
