"""The default batch, measured on the machine that runs it (CPU devices).

The L2 rule (:func:`jaxshear.ensemble.memory.auto_batch`: as many samples per device as keep the
working set within 3/4 of one core's L2 cache) was tuned on one machine and leaves a third
of the speed unused on another (docs/speed.md, "The default batch"). So the first run of a
configuration on a machine times at most :data:`CANDIDATES` batches per device around the
rule's (each a compile, then the median of :data:`REPEATS` timed chunks), and keeps the
rule's choice unless another is at least :data:`GAIN` times faster. The choice is cached
in the user's cache folder (:func:`cache_dir`), keyed by the machine
(:func:`jaxshear.core.machine.fingerprint`: CPU model, L2 per core, ISA level, jaxlib) and the
configuration (the Model, the chunk, the device kind and count), read by every later run
and Dask worker on that machine; a lock makes concurrent runs measure once.
A run too short to repay a measurement (:data:`MIN_WORK`) uses a cached choice or the
rule's. ``JAXSHEAR_AUTOTUNE=0`` or an explicit batch size skips it. Accelerators keep their rule
(every sample that fits their memory). The batch never changes a result.
"""

from __future__ import annotations

import contextlib
import datetime
import hashlib
import json
import os
import tempfile
import time
from pathlib import Path

from jaxshear.core import machine
from jaxshear.ensemble.memory import auto_batch, batch_cache_bytes, even_batch, largest_batch

CANDIDATES = 4  # batches per device timed, at most
REPEATS = 3  # timed chunks per candidate (their median counts)
GAIN = 1.10  # another batch replaces the rule's only if this much faster
TIMED_SECONDS = 0.1  # a timed run lasts about this long (whole chunks, or part of one)
BUDGET_SECONDS = 8.0  # no candidate starts after the measurement has taken this long
# a run shorter than this (cell-updates: about 30 s at 3e9 per second) keeps the rule's
# batch unless a choice is cached: the 5-10 s a measurement takes would not pay
MIN_WORK = 1e11
FORMAT = 1  # of the cache file
ENV_OFF = "JAXSHEAR_AUTOTUNE"
ENV_DIR = "JAXSHEAR_CACHE_DIR"


def enabled() -> bool:
    """Whether runs measure their default batch (``JAXSHEAR_AUTOTUNE=0`` turns it off)."""
    return os.environ.get(ENV_OFF, "1").strip() not in ("0", "false", "no", "off")


def cache_dir() -> Path:
    """The folder of jaxshear's machine cache: ``$JAXSHEAR_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/jaxshear``, else ``~/.cache/jaxshear``."""
    if os.environ.get(ENV_DIR):
        return Path(os.environ[ENV_DIR]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "jaxshear"


def cache_file() -> Path:
    return cache_dir() / "batch.json"


def read_cache() -> dict:
    """The cached choices, {key: entry} ({} where there is no readable cache)."""
    try:
        data = json.loads(cache_file().read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        return {}
    entries = data.get("entries")
    return entries if isinstance(entries, dict) else {}


def clear_cache() -> bool:
    """Remove the cached choices; True if there were any."""
    try:
        cache_file().unlink()
    except FileNotFoundError:
        return False
    return True


def _write_cache(entries: dict) -> None:
    """Replace the cache file atomically (a reader sees the old file or the new one)."""
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".batch.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump({"format": FORMAT, "entries": entries}, f, indent=1, sort_keys=True)
        os.replace(tmp, cache_file())
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def _locked():
    """Hold the cache's lock file (one measurement at a time on a machine); where the
    folder cannot be written, no lock and no cache."""
    try:
        folder = cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        handle = open(folder / "batch.lock", "a")  # noqa: SIM115 (held for the block)
    except OSError:
        yield False
        return
    try:
        try:
            import fcntl

            fcntl.flock(handle, fcntl.LOCK_EX)
        except (ImportError, OSError):  # no POSIX locks: still atomic writes
            pass
        yield True
    finally:
        handle.close()


def configuration(model, chunk: int, devices) -> dict:
    """What the fastest batch depends on besides the machine."""
    d = devices[0]
    return {
        "model": repr(model),
        "chunk": int(chunk),
        "devices": f"{len(devices)} x {d.platform} {getattr(d, 'device_kind', '')}".strip(),
    }


def cache_key(model, chunk: int, devices) -> str:
    text = json.dumps(
        {"machine": machine.fingerprint(), **configuration(model, chunk, devices)}, sort_keys=True
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def candidates(rule_per_device: int, most: int | None = None) -> list[int]:
    """Batches per device to time: the rule's, half of it and two and four times it (one,
    two, four and eight where the rule gives one), at most ``most``."""
    p = max(1, int(rule_per_device))
    ladder = [1, 2, 4, 8] if p == 1 else [p // 2, p, 2 * p, 4 * p]
    if most is not None:
        ladder = [c for c in ladder if c <= most] or [1]
    return sorted(set(ladder))[:CANDIDATES]


def choose(rule_per_device: int, rates: dict[int, float]) -> int:
    """The rule's batch, unless another candidate is at least GAIN times faster (then the
    fastest)."""
    best = max(rates, key=lambda p: rates[p])
    base = rates.get(rule_per_device)
    if base is None or rates[best] >= GAIN * base:
        return best
    return rule_per_device


def measure_all(model, chunk, devices, per_rule, ladder, timer, spent) -> dict[int, float]:
    """Rates of the candidates: the rule's first, then the others from the smallest; none
    starts after BUDGET_SECONDS (the largest cost the most). A candidate that would replace
    the rule is judged against the better of two timings of the rule's (the first timing
    of a process can run slow), the second without a compile."""
    rates: dict[int, float] = {}
    for p in sorted(ladder, key=lambda c: (c != per_rule, c)):
        if rates and time.perf_counter() - spent > BUDGET_SECONDS:
            break
        rates[p] = timer(model, chunk, devices, p, REPEATS, TIMED_SECONDS)
    if per_rule in rates and choose(per_rule, rates) != per_rule:
        again = timer(model, chunk, devices, per_rule, REPEATS, TIMED_SECONDS)
        rates[per_rule] = max(rates[per_rule], again)
    return rates


def default_batch(
    model,
    samples: int,
    devices,
    chunk: int = 256,
    memory_budget=None,
    *,
    timer,
    steps: int | None = None,
    log=None,
) -> tuple[int, str]:
    """(batch, where it came from) for ``samples`` samples of ``model`` on ``devices``:
    the L2 rule's (accelerators: memory's), or on CPU devices the measured batch
    (measured now, or read from the cache). ``memory_budget``: device bytes per device,
    which every candidate must fit. ``timer(model, chunk, devices, per_device, repeats,
    seconds)``: cell-updates per second of such a batch
    (:func:`jaxshear.ensemble.hostloop.time_batch`, the host loop itself). ``log``: told when a
    measurement starts. ``steps``: the run's length; a run of fewer than
    :data:`MIN_WORK` cell-updates is not worth a measurement (it uses a cached choice, or
    the rule's)."""
    devices = tuple(devices)
    n_dev = len(devices)
    cache_bytes = batch_cache_bytes(devices)
    rule = auto_batch(model, samples, n_dev, chunk, memory_budget, cache_bytes)
    if cache_bytes is None:
        return rule, "all that fits the device memory"
    if not enabled():
        return rule, f"the L2 rule; autotuning off ({ENV_OFF}=0)"
    per_rule = -(-rule // n_dev)
    most = None
    if memory_budget is not None:
        most = max(1, largest_batch(model, memory_budget, chunk, 1))
    ladder = candidates(per_rule, most)
    if rule >= samples or ladder == [per_rule]:
        return rule, "the L2 rule: it holds every sample"
    key = cache_key(model, chunk, devices)
    entry = read_cache().get(key)
    work = None if steps is None else samples * steps * model.lattice.n_cells
    if entry is None and work is not None and work < MIN_WORK:
        return rule, f"the L2 rule: a run of {work:.2g} cell-updates does not pay a measurement"
    if entry is None:
        with _locked() as can_cache:
            entries = read_cache() if can_cache else {}
            entry = entries.get(key)
            if entry is None:
                if log is not None:
                    log(f"measuring the fastest batch ({len(ladder)} candidates per device) ...")
                spent = time.perf_counter()
                rates = measure_all(model, chunk, devices, per_rule, ladder, timer, spent)
                entry = {
                    "per_device": choose(per_rule, rates),
                    "rule_per_device": per_rule,
                    "rates": {str(p): r for p, r in rates.items()},
                    "not_measured": [p for p in ladder if p not in rates],
                    "seconds": round(time.perf_counter() - spent, 2),
                    "measured": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
                    "machine": machine.fingerprint(),
                    **configuration(model, chunk, devices),
                }
                entries[key] = entry
                if can_cache:
                    with contextlib.suppress(OSError):
                        _write_cache(entries)
                how = f"measured now in {entry['seconds']:.1f} s"
            else:
                how = f"measured {entry['measured']}, cached in {cache_file()}"
    else:
        how = f"measured {entry['measured']}, cached in {cache_file()}"
    rates = {int(p): float(r) for p, r in entry["rates"].items()}
    rule_per = int(entry["rule_per_device"])
    # a run evens its batches (k batches of ceil(samples / k)): only a candidate that these
    # samples run as measured may replace the rule's batch
    usable = {
        p: r
        for p, r in rates.items()
        if p == rule_per or (even_batch(p * n_dev, samples) == p * n_dev and p <= (most or p))
    }
    per = choose(rule_per, usable) if rule_per in usable else int(entry["per_device"])
    if most is not None:
        per = min(per, most)
    note = (
        ""
        if per == int(entry["per_device"])
        else (
            f" ({entry['per_device']} per device would not run as measured with {samples} samples)"
        )
    )
    batch = min(samples, per * n_dev)
    return batch, (
        f"autotuned, {how}: {per} per device at {rates.get(per, float('nan')):.3g} "
        f"cell-updates/s, the L2 rule's {rule_per} at {rates.get(rule_per, float('nan')):.3g}"
        f"{note}"
    )
