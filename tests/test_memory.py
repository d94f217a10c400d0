"""Memory estimates against what XLA allocates and what the host allocates."""

import math
import tracemalloc

import jax
import jax.numpy as jnp
import pytest

import jaxshear
from jaxshear.core.arithmetic import Arithmetic
from jaxshear.core.lattice import lattice_of
from jaxshear.dynamics import Model
from jaxshear.dynamics.recording import time_grid
from jaxshear.ensemble import memory
from jaxshear.ensemble.simulation import Ensemble, _kernels, auto_batch, bytes_per_sample

DEVICE_FACTOR = (
    2.25  # measured <= estimate <= DEVICE_FACTOR x measured (docs: jaxshear.ensemble.memory)
)
HOST_FACTOR = 2.0


def _allocated(compiled) -> int:
    m = compiled.memory_analysis()
    return (
        m.argument_size_in_bytes
        + m.output_size_in_bytes
        + m.temp_size_in_bytes
        - m.alias_size_in_bytes
    )


def compiled_peaks(model, batch, chunk, devices) -> tuple[int, int]:
    """The bytes XLA allocates for a batch's initial-state kernel and its chunk kernel;
    checks on the way that the estimate's state bytes are those of the traced state."""
    with jax.enable_x64(True):
        k = _kernels(model, chunk, devices)
        ids, seed = jnp.arange(batch), jnp.int64(0)
        state = jax.eval_shape(k["initial"], seed, ids)
        initial = _allocated(k["initial"].lower(seed, ids).compile())
        step = _allocated(
            k["chunk"].lower(state, seed, ids, jnp.int64(0), jnp.int64(chunk)).compile()
        )
    state_bytes = sum(math.prod(x.shape) * x.dtype.itemsize for x in jax.tree.leaves(state))
    assert memory.state_bytes(model) * batch == state_bytes
    return initial, step


@pytest.mark.parametrize(
    ("lattice", "disorder", "size", "arithmetic", "bits", "batch", "chunk"),
    [
        ("square", "site", 32, "exact", None, 4, 16),  # int32 sums
        ("square", "bond", 16, "exact", 32, 3, 64),  # int64 sums
        ("tilted", "site", 32, "float32", None, 2, 16),
        ("hierarchical", "bond", 64, "float64", None, 4, 32),
    ],
)
def test_device_estimate_bounds_the_compiled_kernels(
    lattice, disorder, size, arithmetic, bits, batch, chunk
):
    ens = Ensemble(
        jaxshear.model(lattice, disorder, size, arithmetic=arithmetic, bits=bits),
        samples=batch,
        execution=jaxshear.Execution(batch_size=batch, chunk=chunk, devices=jax.devices()[:1]),
    )
    model = ens.model
    initial, step = compiled_peaks(model, batch, chunk, ens.devices)
    peak = max(initial, step)
    estimate = memory.device_bytes(model, batch, chunk)
    assert peak <= estimate <= DEVICE_FACTOR * peak, (initial, step, estimate)
    # what the runner multiplies by the batch size bounds the peak too
    assert bytes_per_sample(model, chunk) * batch >= peak
    # a budget of the estimate admits the batch, one byte less does not
    assert memory.largest_batch(model, estimate, chunk) == batch
    assert memory.largest_batch(model, estimate - 1, chunk) == batch - 1


AGING = ("mean_density", "persistence", "age_distribution", "refresh_count", "density_correlation")


@pytest.mark.parametrize(
    ("lattice", "disorder", "size", "arithmetic", "observables", "waiting"),
    [
        ("square", "site", 64, "exact", jaxshear.DEFAULT_OBSERVABLES, ()),
        ("tilted", "bond", 32, "float32", jaxshear.DEFAULT_OBSERVABLES, ()),
        ("square", "site", 32, "exact", AGING, (0, 10, 100)),  # field-sized carries
    ],
)
def test_device_estimate_is_within_one_and_a_half_of_the_compiled_peak(
    lattice, disorder, size, arithmetic, observables, waiting
):
    """The state's bytes come from the traced shapes of the initial state and its carries
    (no formula per carry); the estimate, safety factor included, is at least the
    compiled kernels' peak and at most 1.5 times it."""
    batch, chunk = 4, 64
    model = jaxshear.model(
        lattice, disorder, size, arithmetic=arithmetic, observables=observables,
        waiting_times=waiting,
    )  # fmt: skip
    initial, step = compiled_peaks(model, batch, chunk, tuple(jax.devices()[:1]))
    peak = max(initial, step)
    estimate = memory.device_bytes(model, batch, chunk)
    assert peak <= estimate <= 1.5 * peak, (initial, step, estimate)


def test_host_estimate_bounds_the_traced_peak_of_many_samples_on_a_dense_grid():
    steps, samples = 200, 160
    model = jaxshear.model("square", "site", 8)
    snaps = {"snapshot_steps": [0, 100], "snapshot_samples": [0, 1, 2]}
    record = jaxshear.Record(linear_until=steps, **snaps)
    ens = Ensemble(model, samples=samples, steps=steps, seed=3, record=record, keep_states=False)
    warm = jaxshear.Record(linear_until=2, snapshot_steps=[0, 1], snapshot_samples=[0, 1, 2])
    # compile the same shapes outside the trace
    Ensemble(model, samples=samples, steps=2, seed=3, record=warm, keep_states=False).run()
    points = memory.grid_points(steps, steps)
    assert points == ens.grid.size == steps + 1
    tracemalloc.start()
    try:
        ens.run()
        result = ens.result()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert result.values["mean_density"].shape == (samples, points)
    estimate = memory.host_bytes(
        ens.model, samples, ens.batch, points, snapshot_times=2, snapshot_samples=3
    )
    assert peak <= estimate <= HOST_FACTOR * peak, (peak, estimate)


@pytest.mark.parametrize(
    ("steps", "linear_until", "per_decade"),
    [
        *[(0, 10, 10), (5, 10, 10), (10, 10, 10), (11, 10, 10), (12800, 10, 10)],
        *[(4000, 0, 3), (10**6, 100, 10), (2**32 - 1, 10, 10), (777, 20, 57)],
    ],
)
def test_grid_points_counts_the_time_grid(steps, linear_until, per_decade):
    expected = time_grid(steps, linear_until, per_decade).size
    assert memory.grid_points(steps, linear_until, per_decade) == expected


def test_grid_points_bounds_a_grid_of_very_many_points_per_decade():
    expected = time_grid(10**6, 10, 20000).size
    got = memory.grid_points(10**6, 10, 20000)
    assert expected <= got <= expected + 3  # counted, not built: 6 * 20000 log indices


def test_huge_scenes_are_estimated_without_allocating():
    big = Model(lattice_of("square", "site", 100000), Arithmetic("exact"))
    dense = Model(lattice_of("square", "site", 64), Arithmetic("exact"))
    tracemalloc.start()
    try:
        device = memory.device_bytes(big, 1)
        points = memory.grid_points(2**32 - 1, 10**12, 10)
        host = memory.host_bytes(dense, 64, 32, points)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2**20
    assert device > 24 * 10**10  # at least 24 bytes per cell while the field is drawn
    assert points == 2**32
    assert host > 80 * 64 * 2**32


@pytest.mark.parametrize(
    ("lattice", "disorder", "size", "mode", "samples", "n_devices", "batch"),
    [  # the cache rule with a 2 MiB L2: 0.75 * 2 MiB // working set per device
        ("square", "site", 64, "exact", 1000, 2, 108),
        ("square", "site", 64, "float64", 1000, 1, 34),
        ("square", "site", 256, "exact", 1000, 2, 8),
        ("square", "site", 512, "exact", 1000, 2, 2),  # at least one per device
        ("tilted", "bond", 128, "exact", 1000, 2, 38),
        ("square", "site", 8, "exact", 1000, 1, 232),
    ],
)
def test_auto_batch_keeps_the_working_set_in_a_core_cache_unless_memory_limits_it(
    lattice, disorder, size, mode, samples, n_devices, batch
):
    model = Model(lattice_of(lattice, disorder, size), Arithmetic(mode))
    assert auto_batch(model, samples, n_devices) == batch
    per_device = batch // n_devices
    assert per_device == 1 or per_device * memory.working_set_bytes(model) <= 0.75 * 2**21
    assert auto_batch(model, samples, n_devices, cache_bytes=2**22) >= batch
    assert auto_batch(model, 3, n_devices) == min(3, batch)
    assert auto_batch(model, samples, n_devices, memory_budget=2**40) == batch
    fits = memory.device_bytes(model, 6, 256, 2)
    assert auto_batch(model, samples, 2, memory_budget=fits) == min(6, batch)
    assert auto_batch(model, samples, 2, memory_budget=fits - 1) == min(4, batch)
    assert auto_batch(model, samples, n_devices, memory_budget=1) == 1
    # accelerators (no cache rule): every sample, unless the memory budget says less
    assert auto_batch(model, samples, n_devices, cache_bytes=None) == samples
    assert auto_batch(model, samples, 2, memory_budget=fits, cache_bytes=None) == 6


def test_core_cache_bytes_reads_the_level_2_cache_and_falls_back(tmp_path):
    for index, level, size in [("index0", "1", "48K"), ("index2", "2", "1280K")]:
        (tmp_path / index).mkdir()
        (tmp_path / index / "level").write_text(level + "\n")
        (tmp_path / index / "size").write_text(size + "\n")
    assert memory.core_cache_bytes(tmp_path) == 1280 * 2**10
    (tmp_path / "index2" / "size").write_text("2M\n")
    assert memory.core_cache_bytes(tmp_path) == 2 * 2**20
    (tmp_path / "index2" / "size").write_text("garbage\n")
    assert memory.core_cache_bytes(tmp_path) == memory.DEFAULT_L2_BYTES
    assert memory.core_cache_bytes(tmp_path / "absent") == memory.DEFAULT_L2_BYTES
    import jax

    assert memory.batch_cache_bytes(jax.devices("cpu")) == memory.core_cache_bytes()


def _cgroup(root, limit, current):
    root.mkdir()
    (root / "memory.max").write_text(f"{limit}\n")
    (root / "memory.current").write_text(f"{current}\n")
    return root


def test_available_bytes_reads_meminfo_and_a_lower_cgroup_limit(tmp_path):
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:  4000000 kB\nMemFree:  1000 kB\nMemAvailable:  2000000 kB\n")
    none = tmp_path / "none"
    none.mkdir()
    assert memory.available_bytes(meminfo, none) == 2000000 * 1024
    low = _cgroup(tmp_path / "low", 2**30, 2**28)
    assert memory.available_bytes(meminfo, low) == 2**30 - 2**28
    unlimited = _cgroup(tmp_path / "unlimited", "max", 2**28)
    assert memory.available_bytes(meminfo, unlimited) == 2000000 * 1024
    v1 = tmp_path / "v1"
    (v1 / "memory").mkdir(parents=True)
    (v1 / "memory" / "memory.limit_in_bytes").write_text(str(2**29))
    (v1 / "memory" / "memory.usage_in_bytes").write_text(str(2**27))
    assert memory.available_bytes(meminfo, v1) == 2**29 - 2**27
    assert memory.default_budget(10**9) == 8 * 10**8
    assert memory.default_budget(None) is None
    assert memory.available_bytes() > 0  # this machine


class _Device:
    def __init__(self, stats):
        self.stats = stats

    def memory_stats(self):
        return self.stats


def test_device_available_bytes_is_the_smallest_free_accelerator_memory():
    gpus = [_Device({"bytes_limit": 80, "bytes_in_use": 30}), _Device({"bytes_limit": 60})]
    assert memory.device_available_bytes(gpus) == 50
    assert memory.device_available_bytes([*gpus, _Device(None)]) is None
    assert memory.device_available_bytes(jax.devices("cpu")) is None  # the host's memory


# --- the runner refuses, before compiling anything, what does not fit the default budget ---
@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"sizes": [100000], "steps": 10}, r"size 100000 needs about .* GiB of memory per sample"),
        (
            {"sizes": [8], "samples": 20000, "steps": 20000, "grid": {"linear_until": 20000}},
            r"size 8 needs about .* GiB of host memory \(20000 samples x 20001 grid points\)",
        ),
        (
            {"sizes": [64], "steps": 10**6, "snapshots": {"steps": list(range(0, 10**6, 2))}},
            r"size 64 needs about .* GiB of host memory \(16 samples x 61 grid points, 500000 "
            r"snapshots of 1 samples\)",
        ),
        (
            {"sizes": [8], "steps": 4 * 10**9, "grid": {"linear_until": 10**12}},
            r"size 8 needs about .* of host memory \(16 samples x 4000000001 grid points\)",
        ),
    ],
)
def test_what_cannot_fit_the_default_budget_is_refused_before_compiling(
    tmp_path, monkeypatch, changes, message
):
    import jaxshear
    from jaxshear import cli
    from jaxshear.runs import runner

    monkeypatch.setattr(memory, "available_bytes", lambda *a, **k: 16 * 2**30)
    compiled = []
    monkeypatch.setattr(runner._Run, "go", lambda self: compiled.append(1))
    scene = jaxshear.Scene(name="big", **changes)
    full = (
        message + r", more than the memory budget of 12\.8 GiB \(80% of the 16\.0 GiB available\)"
    )
    with pytest.raises(runner.RunError, match=full):
        jaxshear.run(scene, output=tmp_path / "big.nc")
    assert not compiled
    assert not list(tmp_path.iterdir())
    (tmp_path / "big.toml").write_text(scene.to_toml())
    assert cli.main(["run", str(tmp_path / "big.toml"), "-o", str(tmp_path / "big.nc")]) == 2
