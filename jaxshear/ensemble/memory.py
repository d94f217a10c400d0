"""Memory estimates of a run, device and host, from the shapes alone (nothing is compiled
or allocated), and the memory the machine has for this process.

Device: one batch's peak is the larger of its initial-state kernel and its chunk kernel,
each counted from the buffers XLA allocates for it (``compiled.memory_analysis()``:
arguments + outputs + temporaries - donated aliases), measured on the square and tilted
lattices (site and bond), the hierarchical lattice, exact int32 and int64 sums, float32
and float64, sizes 32..1024, batches of 1..16 samples and chunks of 16..256 steps
(JAX 0.10.2, XLA:CPU):

- the chunk: the state (the field in the path dtype, the int64 running total, the
  previous band, the hierarchical block pyramid; donated, so it is counted once), the
  int64 record buffers of a chunk (samples x chunk per record), the int8 choices of one
  sweep (L x Wc per sample; none on the hierarchical lattice), about 35 bytes per column
  of per-step band arrays (the band, its indices, its fresh draws; 60 on the hierarchical
  lattice), and in float modes a copy of the field;
- the initial state: one uint32 word per public cell and its int64 level (12 bytes per
  public cell), the internal-layout field, and the int64 levels summed for the running
  total: 24 bytes per cell with ``mean_density`` (measured 23.7-24.0 for N >= 64; 16.4
  at N = 32), 16 without it; and the carries that hold whole fields per waiting time
  (``density_correlation``: waiting times x cells x bytes per level, in both kernels;
  its measurement at the grid points, column by column, takes less than a chunk:
  measured on the square, tilted and hierarchical lattices, N = 32 and 64).

The state's bytes (the field, the pyramid, every carry's leaves) are not a formula: they
come from the shapes of the initial state traced abstractly
(:func:`jaxshear.dynamics.state_shape`; nothing is allocated, so a new carry needs no
edit here). The formulas below bound the other terms (with the state they come within
1.02-1.05x of the measured totals on the square and tilted lattices, 1.31x on the
hierarchical one) and are multiplied by :data:`DEVICE_SAFETY`: the estimate is 1.27-1.35
times the compiled peak there (tests/test_memory.py checks at least 1 and at most 1.5 on
three scenes), 1.64 on the hierarchical lattice. States kept on the device after a batch
finishes (an :class:`~jaxshear.ensemble.simulation.Ensemble` with ``keep_states``) add one
:func:`state_bytes` per sample.

Host: the recorders hold, per sample, per grid point and per record, the value and the
cumulative sum as Python ints in object arrays (8-byte pointers and 28-32-byte ints:
measured 60 bytes, counted 80); assembling a result copies one batch's recorder through
int64 words and back (measured about 100 bytes per entry, counted 128, for two batches at
a time); the result holds float64 values and window averages per observable; snapshots
are kept in the stored dtype per batch and assembled as float64 in the public layout; the
Dataset holds (size, sample, point) float64 arrays per observable, value and window.

The budget and the refusals: docs/long-runs.md ("Memory").
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from jaxshear import dynamics
from jaxshear.core import machine

DEVICE_SAFETY = 1.25  # on the device formula: allocator slack, kernels not measured
HOST_SAFETY = 1.25  # on the host formula: NumPy and Python temporaries not itemised
BUDGET_FRACTION = 0.8  # of the available memory, for the default budget
# resident memory of a process that imported jax and jaxshear and ran one tiny chunk
# (measured: 316 MiB; JAX's runtime, XLA and the first compiled kernels), and what
# every further compiled configuration adds (measured about 20 MiB)
RUNTIME_BYTES = 384 * 2**20
COMPILE_BYTES = 32 * 2**20

RECORD_ENTRY = 80  # host bytes of one recorded entry (value and cumulative sum)
TABLE_COPY_ENTRY = 128  # transient host bytes per entry while a batch's records are copied
CHUNK_BYTES_FIXED = 4096  # per device: the scalars and small buffers of a kernel
LOG_EXACT = 2**16  # grid_points counts log-spaced points exactly up to this many


def grid_points(steps: int, linear_until: int = 10, points_per_decade: int = 10) -> int:
    """Number of points of :func:`jaxshear.time_grid` (exact while the log part has at
    most :data:`LOG_EXACT` candidate indices, an upper bound beyond), without building
    the grid: microseconds for any steps and linear_until."""
    steps, lu, ppd = int(steps), int(linear_until), int(points_per_decade)
    if steps <= lu:
        return steps + 1
    n_log = math.ceil(math.log10(max(steps, 1)) * ppd) + 1
    if n_log <= LOG_EXACT:
        log = np.rint(10.0 ** (np.arange(n_log) / ppd))
        inside = np.unique(log[(log > lu) & (log < steps)])
        return lu + 1 + inside.size + 1
    # below x* = 1 / (10**(1/ppd) - 1) successive points are less than 1 apart, so every
    # integer there is a grid point; above it every index gives its own point
    xstar = 1.0 / math.expm1(math.log(10.0) / ppd)
    edge = min(max(xstar, lu + 1.0), float(steps))
    dense = max(0, math.ceil(edge) - (lu + 1))
    sparse = math.ceil(ppd * math.log10(steps)) - math.floor(ppd * math.log10(edge)) + 1
    return lu + 1 + max(0, min(dense + sparse, steps - lu - 1)) + 1


def _item(model) -> int:
    return np.dtype(model.dtype).itemsize


def _blocks(lat) -> int:
    return sum((lat.segments * lat.branches) ** k for k in range(lat.generations))


def _nbytes(tree) -> int:
    return sum(math.prod(x.shape) * np.dtype(x.dtype).itemsize for x in jax.tree.leaves(tree))


def pyramid_bytes(model) -> int:
    """One sample's hierarchical block pyramid (costs in the path dtype, levels
    0..n-1), kept across steps at T = 0; 0 on the other lattices and at T > 0 (each
    step computes it: :func:`thermal_bytes`). From the traced state's shapes."""
    return _nbytes(dynamics.state_shape(model).pyramid)


def carry_bytes(model) -> dict[str, int]:
    """Device bytes of each carry's leaves for one sample, from the shapes its ``init``
    traces to (nothing allocated): a new carry needs no formula here."""
    with jax.enable_x64(True):
        levels = jax.ShapeDtypeStruct(model.lattice.internal_shape, jnp.int64)
        return {
            c.name: _nbytes(jax.eval_shape(lambda lv, c=c: c.init(model, lv), levels))
            for c in model.carries
        }


def thermal_bytes(model) -> int:
    """What one sample's step computes at T > 0 beside the field: the free energies (the
    fronts of every column, or every block of the hierarchical lattice) in the model's
    thermal dtype, and in exact mode the float64 densities of the levels; 0 at T = 0."""
    if model.temperature == 0:
        return 0
    lat = model.lattice
    item = np.dtype(model.thermal_dtype).itemsize
    free = _blocks(lat) if lat.is_hierarchical else lat.length * lat.compact_width
    densities = lat.n_cells if model.arithmetic.exact else 0
    return (free + densities) * item


def state_bytes(model) -> int:
    """Device bytes of one sample's state: the field, the pyramid and what the
    observables carry, from the shapes of the traced initial state
    (:func:`jaxshear.dynamics.state_shape`)."""
    return _nbytes(dynamics.state_shape(model))


def carry_notes(model) -> str:
    """What the large carries of one sample hold, for the message that refuses a sample
    that does not fit ("; ..." for each carry that says, else "")."""
    notes = [c.memory(model) for c in model.carries if c.memory is not None]
    return "".join(f"; {n}" for n in notes if n)


def _public_cells(lat) -> int:
    return math.prod(lat.public_shape)


def device_parts(model, chunk: int = 256) -> dict:
    """Per-sample device bytes of the two largest kernels of a batch, before the safety
    factor: ``chunk`` (a chunk of ``chunk`` steps) and ``initial`` (the initial state)."""
    lat, item = model.lattice, _item(model)
    per_column = 64 if lat.is_hierarchical else 40
    small = per_column * lat.length + 4 * (lat.compact_width + 2) * item
    work = small
    if not lat.is_hierarchical:
        work += lat.length * lat.compact_width  # int8 choices of one sweep
    work += thermal_bytes(model)
    records = 8 * chunk * model.step_record_width
    chunk_bytes = state_bytes(model) + records + work
    initial = 12 * _public_cells(lat) + lat.n_cells * item + 2 * pyramid_bytes(model) + small
    if dynamics.carries_reading_levels(model):  # e.g. the running total: the levels
        initial += 8 * lat.n_cells  # are summed in int64
    # carries that keep whole fields (density_correlation's levels per waiting time:
    # those that say what their bytes are, ``memory``) count in the initial kernel too
    sizes = carry_bytes(model)
    initial += sum(sizes[c.name] for c in model.carries if c.memory is not None)
    return {"chunk": chunk_bytes, "initial": initial}


def device_bytes(
    model, batch: int, chunk: int = 256, n_devices: int = 1, kept_samples: int = 0
) -> int:
    """Peak device memory of one device while a batch of ``batch`` samples (split over
    ``n_devices``) starts and runs chunks of ``chunk`` steps, with the states of
    ``kept_samples`` other samples (finished batches kept) on the devices too. On CPU
    the devices share the host's memory: the machine needs ``n_devices`` times this."""
    per_device = -(-int(batch) // int(n_devices))
    parts = device_parts(model, chunk)
    peak = per_device * max(parts.values()) + CHUNK_BYTES_FIXED
    kept = -(-int(kept_samples) // int(n_devices)) * state_bytes(model)
    return math.ceil(DEVICE_SAFETY * peak) + kept


def host_parts(
    model,
    samples: int,
    batch: int,
    points: int,
    *,
    chunk: int = 256,
    snapshot_times: int = 0,
    snapshot_samples: int = 0,
    initial_field: bool = False,
    last_refresh: bool = False,
) -> tuple[int, int]:
    """(kept, transient) host bytes of one size's run, before the safety factor: what
    stays allocated once the size is finished (its recorders, its result, its snapshots,
    the initial levels of a given initial_field), and the largest extra allocation while
    it runs and is assembled (a chunk's records, a snapshot's copy of a batch's field,
    two batches' recorder copies); ``last_refresh``: the snapshots' last-refresh steps
    too (int32, internal and public)."""
    lat, item = model.lattice, _item(model)
    samples, batch, points = int(samples), int(batch), int(points)
    n_rec = model.record_width  # record entries (moments included)
    n_obs = model.value_width  # values (a record's moments reduce to one)
    n_batches = -(-samples // batch)
    padded = n_batches * batch
    recorders = RECORD_ENTRY * padded * points * n_rec
    result = 2 * 8 * samples * points * n_obs
    grid = 4 * 8 * points
    public = _public_cells(lat)
    snap_q, snap_p = min(int(snapshot_samples), samples), int(snapshot_times)
    snapshots = snap_q * snap_p * (lat.n_cells * item + public * 8)
    if last_refresh:
        snapshots += snap_q * snap_p * (lat.n_cells + public) * 4
    levels0 = samples * (lat.n_cells + public) * 8 if initial_field else 0
    kept = recorders + result + grid + snapshots + levels0
    tables = TABLE_COPY_ENTRY * min(2, n_batches) * batch * points * n_rec
    records = 4 * 8 * batch * chunk * model.step_record_width
    snapshot_copy = 0
    if snap_p:
        snapshot_copy = batch * lat.n_cells * item + 3 * 8 * min(batch, snap_q) * public
    transient = max(tables, records, snapshot_copy)
    return kept, transient


def host_bytes(
    model,
    samples: int,
    batch: int,
    points: int,
    *,
    chunk: int = 256,
    snapshot_times: int = 0,
    snapshot_samples: int = 0,
    initial_field: bool = False,
) -> int:
    """Peak host memory of one size's run (without the Dataset of a scene:
    :func:`dataset_bytes`), with :data:`HOST_SAFETY`. ``points``: the time grid's
    length (:func:`grid_points`)."""
    kept, transient = host_parts(
        model,
        samples,
        batch,
        points,
        chunk=chunk,
        snapshot_times=snapshot_times,
        snapshot_samples=snapshot_samples,
        initial_field=initial_field,
    )
    return math.ceil(HOST_SAFETY * (kept + transient))


def dataset_bytes(
    n_sizes: int, samples: int, points: int, n_observables: int, snapshot_bytes: int = 0
) -> int:
    """Host bytes of a scene's Dataset, with :data:`HOST_SAFETY`: per observable, value
    and window, a (size, sample, point) float64 array of every sample (``samples``: the
    largest count, ``points``: the longest grid) and the (size, point) mean and standard
    error, the derived densities; the snapshots (float64, public layout); while it is
    written, one more copy of its largest variable."""
    per_sample = 8 * int(n_sizes) * int(samples) * int(points)
    per_size = 8 * int(n_sizes) * int(points)
    total = int(n_observables) * 2 * (per_sample + 2 * per_size) + 4 * per_size
    total += int(snapshot_bytes) + max(per_sample, int(snapshot_bytes))
    return math.ceil(HOST_SAFETY * total)


def snapshot_bytes(
    model, snapshot_times: int, snapshot_samples: int, last_refresh: bool = False
) -> int:
    """Float64 public-layout bytes of one size's snapshots (and int32 last-refresh steps
    beside them, with ``last_refresh``)."""
    per_cell = 8 + (4 if last_refresh else 0)
    return int(snapshot_times) * int(snapshot_samples) * _public_cells(model.lattice) * per_cell


# --- what the machine has --------------------------------------------------------------
def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except (OSError, ValueError):
        return None
    return int(text) if text.isdigit() else None


def _meminfo_available(meminfo: Path) -> int | None:
    try:
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_available(root: Path) -> int | None:
    """Room left under this process's cgroup memory limit (v2, then v1), if it has one."""
    rel = ""
    try:
        for line in Path("/proc/self/cgroup").read_text().splitlines():
            parts = line.split(":", 2)
            if len(parts) == 3 and (parts[0] == "0" or "memory" in parts[1].split(",")):
                rel = parts[2].lstrip("/")
                if parts[0] == "0":
                    break
    except OSError:
        pass
    best = None
    for folder in {root / rel, root} if rel else {root}:
        for limit_name, usage_name in (
            ("memory.max", "memory.current"),
            ("memory/memory.limit_in_bytes", "memory/memory.usage_in_bytes"),
            ("memory.limit_in_bytes", "memory.usage_in_bytes"),
        ):
            limit = _read_int(folder / limit_name)
            if limit is None or limit >= 2**60:  # "max" or v1's "no limit"
                continue
            usage = _read_int(folder / usage_name) or 0
            room = max(0, limit - usage)
            best = room if best is None else min(best, room)
    return best


def available_bytes(
    meminfo: Path = Path("/proc/meminfo"), cgroup: Path = Path("/sys/fs/cgroup")
) -> int | None:
    """Host memory this process can still use: Linux's MemAvailable, or the room under
    the cgroup (v2 or v1) memory limit if that is less; elsewhere the available (else
    the total) physical pages; None if none of these can be read."""
    found = [v for v in (_meminfo_available(meminfo), _cgroup_available(cgroup)) if v is not None]
    if found:
        return min(found)
    for name in ("SC_AVPHYS_PAGES", "SC_PHYS_PAGES"):
        try:
            pages, size = os.sysconf(name), os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            continue
        if pages > 0 and size > 0:
            return pages * size
    return None


def device_available_bytes(devices) -> int | None:
    """The smallest free memory of the accelerators in ``devices`` (bytes_limit -
    bytes_in_use of their memory_stats), or None where devices report none (CPU: its
    devices use the host's memory, :func:`available_bytes`)."""
    free = []
    for d in devices:
        try:
            stats = d.memory_stats()
        except Exception:  # backends without memory statistics
            stats = None
        if not stats or "bytes_limit" not in stats:
            return None
        free.append(int(stats["bytes_limit"]) - int(stats.get("bytes_in_use", 0)))
    return min(free) if free else None


def default_budget(available: int | None) -> int | None:
    """The memory budget when none is given: :data:`BUDGET_FRACTION` of ``available``
    (None: no limit known)."""
    return None if available is None else int(BUDGET_FRACTION * available)


def human_bytes(n: float) -> str:
    """1536 -> '1.5 KiB'."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"


def largest_batch(
    model, device_budget: float, chunk: int = 256, n_devices: int = 1, kept_samples: int = 0
) -> int:
    """The largest batch (a multiple of ``n_devices``) whose :func:`device_bytes` fits
    ``device_budget`` bytes per device; 0 if not even one sample per device fits."""
    n_devices = int(n_devices)
    room = device_budget - device_bytes(model, 0, chunk, n_devices, kept_samples)
    if room < 0:
        return 0
    per = max(device_parts(model, chunk).values())
    k = max(0, int(room / (DEVICE_SAFETY * per)) + 1)
    while k > 0 and device_bytes(model, k * n_devices, chunk, n_devices, kept_samples) > (
        device_budget
    ):
        k -= 1
    return k * n_devices


# --- default batch sizes ------------------------------------------------------------
CACHE_FRACTION = 0.75  # of a core's L2 cache: the working set per device of the default batch
DEFAULT_L2_BYTES = 2 * 2**20  # where the machine does not say (Linux sysfs)


def core_cache_bytes(root: Path = Path("/sys/devices/system/cpu/cpu0/cache")) -> int:
    """The size of one core's level-2 cache (sysfs), or :data:`DEFAULT_L2_BYTES`."""
    size = machine.l2_bytes(root)
    return DEFAULT_L2_BYTES if size is None else size


def batch_cache_bytes(devices) -> int | None:
    """The ``cache_bytes`` of :func:`auto_batch` for a run on ``devices``: one core's L2
    cache on CPU devices, None (no cache rule) on accelerators."""
    return core_cache_bytes() if devices and devices[0].platform == "cpu" else None


def working_set_bytes(model, chunk: int = 256) -> int:
    """Bytes one sample of a batch touches at every step (what :func:`auto_batch` keeps
    near the cores' caches): the field (stored densities), the int8 choices of one
    sweep, the front with its ghost cells, and the per-step record buffers of a chunk.
    Not the memory a batch needs: see :func:`bytes_per_sample`."""
    lat = model.lattice
    item = np.dtype(model.dtype).itemsize
    field = lat.n_cells * item
    choices = lat.length * lat.compact_width
    if lat.is_hierarchical:  # the block pyramid: the costs of levels 0..n-1
        choices = pyramid_bytes(model)
    choices += thermal_bytes(model)  # T > 0: the free energies the step computes
    small = 4 * (lat.compact_width + 2) * item + 16 * lat.length + 8 * chunk * 3
    return field + choices + small


def bytes_per_sample(model, chunk: int = 256) -> int:
    """Device memory one sample adds to a batch at its peak (the larger of the initial
    state's and a chunk's allocations, with the safety factor; see
    :func:`device_bytes`, which also counts a batch's fixed part)."""
    return math.ceil(DEVICE_SAFETY * max(device_parts(model, chunk).values()))


def even_batch(batch: int, samples: int) -> int:
    """The batch a run of ``samples`` samples uses for a default of ``batch``: as many
    batches as ``batch`` gives, filled evenly (one compiled shape for all of them)."""
    batch = max(1, min(batch, samples))
    return -(-samples // -(-samples // batch))


def auto_batch(
    model,
    samples: int,
    n_devices: int,
    chunk: int = 256,
    memory_budget=None,
    cache_bytes: int | None = DEFAULT_L2_BYTES,
) -> int:
    """Default samples per batch. On CPU devices (``cache_bytes``: one core's L2 cache,
    :func:`core_cache_bytes`), per device as many samples as keep the working set
    (:func:`working_set_bytes`) within :data:`CACHE_FRACTION` of it, at least one: a chunk
    runs as one kernel per device (:mod:`jaxshear.core.devices`), and a batch whose field and
    choices stay in the core's cache for all its steps runs fastest. Measured on 2 devices
    (2 MiB of L2 per core; CPU time per cell-update, square site, exact): N = 128, batches
    of 4, 8, 16, 32, 64 samples 0.57-0.62, 0.47-0.49, 0.45-0.48, 0.43-0.47, 0.58 ns; N =
    256, batches of 2, 4, 8, 16, 32 0.45-0.46, 0.42-0.46, 0.40-0.41, 0.44, 0.53 ns; N =
    512, batches of 2, 4, 8, 16 0.37-0.39, 0.38-0.39, 0.40-0.42, 0.50-0.52 ns (docs/speed.md).
    ``cache_bytes=None`` (accelerators): every sample in one batch. With ``memory_budget``
    (device bytes, per device), at most the largest batch that fits it
    (:func:`largest_batch`; at least one).
    """
    batch = samples
    if cache_bytes is not None:
        per_device = int(CACHE_FRACTION * cache_bytes) // working_set_bytes(model, chunk)
        batch = min(samples, max(1, per_device) * n_devices)
    if memory_budget is not None:
        fits = largest_batch(model, memory_budget, chunk, n_devices)
        batch = min(batch, max(fits, 1))
    return batch
