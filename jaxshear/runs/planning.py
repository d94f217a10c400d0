"""The memory plan of a scene before anything compiles: per size, the samples, the batch
size and the memory estimates checked against the budget (:func:`plan`), and
:class:`RunError`, which the runs layer raises. The contract: docs/long-runs.md.
"""

from __future__ import annotations

from jaxshear.ensemble import autotune, memory
from jaxshear.ensemble.hostloop import time_batch
from jaxshear.ensemble.memory import auto_batch, batch_cache_bytes
from jaxshear.files.scene import Scene

human_bytes = memory.human_bytes


class RunError(Exception):
    """A run that cannot start or resume as asked (the message says why)."""


def _part_samples(scene: Scene, samples) -> list[tuple[int, int]]:
    """Per size, the sample range [start, stop) this run covers."""
    if samples is None:
        return [(0, s) for s in scene.samples]
    start, stop = samples
    if not (isinstance(start, int) and isinstance(stop, int)) or start < 0 or stop <= start:
        raise RunError(
            f"samples must be a range START:STOP with 0 <= START < STOP, got {start}:{stop}"
        )
    return [(min(start, s), min(stop, s)) for s in scene.samples]


PENDING_BYTES = 64 * 2**20  # finished batches' states wait at most this long to be saved


def _waiting(model, others: int) -> int:
    """How many finished samples' states can wait on the devices to be saved (the runner
    saves and frees them before they exceed :data:`PENDING_BYTES`)."""
    return min(others, PENDING_BYTES // max(1, memory.state_bytes(model)) + 1)


HINT = "use smaller sizes, fewer samples, grid points or snapshots, or --memory-budget"


def _budgets(memory_budget, devices):
    """(host budget, device budget per device or None when the devices use the host's
    memory, runtime bytes to count, the budgets in words)."""
    dev_free = memory.device_available_bytes(devices)  # None on CPU
    if memory_budget is not None:
        b = float(memory_budget)
        words = f"the memory budget of {human_bytes(b)}"
        return b, None if dev_free is None else b, 0, words, words
    host_free = memory.available_bytes()
    host = memory.default_budget(host_free)
    pct = round(100 * memory.BUDGET_FRACTION)
    words = (
        "no memory budget"
        if host is None
        else f"the memory budget of {human_bytes(host)} ({pct}% of the "
        f"{human_bytes(host_free)} available)"
    )
    dev = dev_words = None
    if dev_free is not None:
        dev = memory.default_budget(dev_free)
        dev_words = (
            f"the device memory budget of {human_bytes(dev)} ({pct}% of the "
            f"{human_bytes(dev_free)} free on a device)"
        )
    return host, dev, memory.RUNTIME_BYTES, words, dev_words or words


def _accumulate(acc, model, count, points, kept, transient, snap_t, snap_q, last_refresh) -> dict:
    """The host memory of the sizes planned so far, with one more size."""
    return {
        "kept": acc["kept"] + kept,
        "transient": max(acc["transient"], transient),
        "samples": max(acc["samples"], count),
        "points": max(acc["points"], points),
        "snapshots": acc["snapshots"] + memory.snapshot_bytes(model, snap_t, snap_q, last_refresh),
        "sizes": acc["sizes"] + 1,
    }


def _host_estimate(acc, model, count, batch, points, chunk, snap_t, snap_q, n_obs, last_refresh):
    """(kept, transient, total) host bytes of this size, the total for the run so far
    with this size: every size's records and results stay until the Dataset is built."""
    kept, transient = memory.host_parts(
        model,
        count,
        batch,
        points,
        chunk=chunk,
        snapshot_times=snap_t,
        snapshot_samples=snap_q,
        last_refresh=last_refresh,
    )
    new = _accumulate(acc, model, count, points, kept, transient, snap_t, snap_q, last_refresh)
    data = memory.dataset_bytes(
        new["sizes"], new["samples"], new["points"], n_obs, new["snapshots"]
    )
    return kept, transient, memory.HOST_SAFETY * (new["kept"] + new["transient"]) + data


def plan(
    scene,
    *,
    batch_size=None,
    chunk=256,
    samples=None,
    memory_budget=None,
    devices=None,
    batches: dict | None = None,
) -> list[dict]:
    """Per size: samples, batch size and memory estimates (device per batch, host for the
    run so far), checked against the budget (default: 80% of the memory available, see
    jaxshear.ensemble.memory) before anything is compiled. Raises RunError, one line naming the
    size, the estimate and the budget, for a size that does not fit. ``batches``: size ->
    the default batch to start from instead of the L2 rule's (:func:`autotuned`); a
    default batch is cut to fit the budget."""
    import jax

    devices = tuple(devices if devices is not None else jax.devices())
    n_dev = len(devices)
    host_budget, dev_budget, runtime, words, dev_words = _budgets(memory_budget, devices)
    shared = dev_budget is None  # CPU: the devices' memory is the host's
    out = []
    kept_states = 0  # finished batches' states are freed once saved (see _Run): none kept
    acc = {"kept": 0, "transient": 0, "samples": 0, "points": 0, "snapshots": 0, "sizes": 0}
    for n, steps, (a, b) in zip(
        scene.sizes, scene.steps_per_size, _part_samples(scene, samples), strict=True
    ):
        if b <= a:
            continue
        model = scene.model(n)
        count = b - a
        points = memory.grid_points(steps, scene.grid.linear_until, scene.grid.points_per_decade)
        snap_t = len(scene.snapshots.steps_for(n))
        snap_q = sum(a <= i < b for i in scene.snapshots.samples) if snap_t else 0
        compiled = runtime and runtime + memory.COMPILE_BYTES * (len(out) + 1)

        cache = batch_cache_bytes(devices)
        default = (batches or {}).get(n) or auto_batch(model, count, n_dev, chunk, None, cache)
        batch = min(batch_size or default, count)
        host = _host_estimate(
            acc,
            model,
            count,
            batch,
            points,
            chunk,
            snap_t,
            snap_q,
            model.value_width,
            scene.snapshots.last_refresh,
        )[2]
        if host_budget is not None and host + compiled > host_budget:
            raise RunError(
                f"size {n} needs about {human_bytes(host + compiled)} of host memory "
                f"({count} samples x {points} grid points"
                + (f", {snap_t} snapshots of {snap_q} samples" if snap_q else "")
                + f"), more than {words}; {HINT}"
            )
        one = memory.device_bytes(model, 1, chunk, 1)
        if host_budget is not None:
            if shared:  # what the host part leaves, shared by the devices
                room = (host_budget - host - compiled - kept_states) / n_dev
            else:
                room = dev_budget - kept_states / n_dev
            fits = memory.largest_batch(model, room, chunk, 1)
            if fits < 1:
                need = f"size {n} needs about {human_bytes(one)} of"
                if not shared:
                    msg = f"{need} device memory per sample, more than {dev_words}"
                elif one > host_budget:
                    msg = f"{need} memory per sample, more than {words}"
                else:
                    msg = (
                        f"{need} memory per sample, more than the {human_bytes(max(room, 0))} "
                        f"left of {words} beside {human_bytes(host + compiled)} for the host"
                    )
                raise RunError(f"{msg}{memory.carry_notes(model)}; {HINT}")
            if batch_size is None:  # with the finished states waiting to be saved
                while (
                    batch > 1
                    and memory.device_bytes(
                        model, batch, chunk, min(n_dev, batch), _waiting(model, count - batch)
                    )
                    > room
                ):
                    batch -= min(n_dev, batch)
        batch = memory.even_batch(batch, count)  # the Ensemble evens its batches
        n_used = min(n_dev, batch)
        device = memory.device_bytes(
            model, batch, chunk, n_used, kept_samples=_waiting(model, count - batch)
        )
        kept, transient, host = _host_estimate(
            acc,
            model,
            count,
            batch,
            points,
            chunk,
            snap_t,
            snap_q,
            model.value_width,
            scene.snapshots.last_refresh,
        )
        if host_budget is not None:
            need = host + compiled + (n_used * device + kept_states if shared else 0)
            if shared and need > host_budget:
                raise RunError(
                    f"size {n} needs about {human_bytes(need)} of memory (batches of {batch}, "
                    f"{human_bytes(host)} of it on the host), more than {words}; {HINT}"
                )
            if not shared and device + kept_states / n_dev > dev_budget:
                raise RunError(
                    f"size {n} needs about {human_bytes(device)} of device memory per device "
                    f"(batches of {batch}), more than {dev_words}; {HINT}"
                )
        acc = _accumulate(
            acc, model, count, points, kept, transient, snap_t, snap_q, scene.snapshots.last_refresh
        )
        out.append(
            {
                "size": n,
                "steps": steps,
                "first_sample": a,
                "samples": count,
                "batch": batch,
                "points": points,
                "bytes_per_sample": one,
                "bytes_per_batch": n_used * device,  # on all devices, kept states included
                "host_bytes": host,  # host memory of the run up to this size, Dataset included
            }
        )
    if not out:
        raise RunError(
            f"samples {samples[0]}:{samples[1]} holds no sample of any size "
            f"(sizes have {list(scene.samples)} samples)"
        )
    return out


def autotuned(
    scene,
    sizes,
    *,
    batch_size=None,
    chunk=256,
    samples=None,
    memory_budget=None,
    devices=None,
    log=None,
) -> list[dict]:
    """The plan ``sizes`` (of :func:`plan`, same arguments) with each size's default batch
    measured on this machine (:func:`jaxshear.ensemble.autotune.default_batch`: at most 4 compiled
    candidates the first time a configuration runs here, the cache after), cut to fit the
    budget; each size's ``batch_source`` says where its batch came from. Call it after
    :func:`plan` has accepted the scene, so that a refused scene compiles nothing."""
    import jax

    devices = tuple(devices if devices is not None else jax.devices())
    if batch_size is not None:
        return [{**p, "batch_source": "given (batch_size)"} for p in sizes]
    chosen, sources = {}, {}
    for p in sizes:
        model = scene.model(p["size"])
        say = None if log is None else (lambda m, n=p["size"]: log(f"size {n}: {m}"))
        chosen[p["size"]], sources[p["size"]] = autotune.default_batch(
            model, p["samples"], devices, chunk, None, timer=time_batch, steps=p["steps"], log=say
        )
    tuned = plan(
        scene,
        chunk=chunk,
        samples=samples,
        memory_budget=memory_budget,
        devices=devices,
        batches=chosen,
    )
    out = []
    for p in tuned:
        source = sources[p["size"]]
        if p["batch"] < memory.even_batch(chosen[p["size"]], p["samples"]):
            source += f"; cut to {p['batch']} to fit the memory budget"
        out.append({**p, "batch_source": source})
    return out


def log_plan(log, sizes) -> None:
    if log is None:
        return
    for p in sizes:
        source = f" ({p['batch_source']})" if p.get("batch_source") else ""
        log(
            f"size {p['size']}: {p['samples']} samples in batches of {p['batch']}{source}, about "
            f"{human_bytes(p['bytes_per_batch'])} of memory per batch"
        )
