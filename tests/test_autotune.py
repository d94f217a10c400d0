"""The measured default batch (jaxshear.ensemble.autotune): the candidates and the 10 % rule, the
cache keyed by machine and configuration (written atomically, read by later runs, one
measurement under concurrent runs), the switches that skip it, the host-loop timer, and
a run whose plan says where its batch came from. The suite runs with autotuning off
(conftest.py); these tests turn it on, mostly with a made-up timer (no compilation)."""

import json
import threading
import time

import jax
import numpy as np
import pytest

import jaxshear
from jaxshear.core import machine
from jaxshear.ensemble import autotune
from jaxshear.ensemble.hostloop import time_batch
from jaxshear.ensemble.memory import working_set_bytes
from jaxshear.runs.planning import autotuned, plan


@pytest.fixture
def tuning(monkeypatch, tmp_path):
    monkeypatch.setenv("JAXSHEAR_AUTOTUNE", "1")
    monkeypatch.setenv("JAXSHEAR_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


class FakeTimer:
    """Rates by batch per device, counting calls (and optionally slow)."""

    def __init__(self, rates, delay=0.0):
        self.rates, self.delay, self.calls = rates, delay, []
        self.lock = threading.Lock()

    def __call__(self, model, chunk, devices, per_device, repeats, seconds):
        with self.lock:
            self.calls.append(per_device)
        time.sleep(self.delay)
        return self.rates[per_device]


MODEL = jaxshear.model("square", "site", 256)
CPU = (jax.devices("cpu")[0],)


def rule(model=MODEL, samples=64):
    return autotune.auto_batch(model, samples, 1, 256, None, autotune.batch_cache_bytes(CPU))


def ladder(model=MODEL):
    return autotune.candidates(rule(model))


def test_the_candidates_surround_the_rule():
    assert autotune.candidates(1) == [1, 2, 4, 8]
    assert autotune.candidates(6) == [3, 6, 12, 24]
    assert autotune.candidates(7) == [3, 7, 14, 28]
    assert autotune.candidates(6, most=12) == [3, 6, 12]
    assert autotune.candidates(6, most=2) == [1]


def test_a_measurement_that_runs_long_stops_before_the_next_candidate(tuning, monkeypatch):
    monkeypatch.setattr(autotune, "BUDGET_SECONDS", 0.05)
    fake = FakeTimer(dict.fromkeys(ladder(), 1.0), delay=0.06)
    autotune.default_batch(MODEL, 64, CPU, 256, timer=fake)
    assert fake.calls == [rule()]  # the rule's, then the budget is spent
    (entry,) = autotune.read_cache().values()
    assert entry["not_measured"] == [c for c in ladder() if c != rule()]


def test_another_batch_replaces_the_rule_only_when_ten_percent_faster():
    assert autotune.choose(2, {1: 1.0, 2: 2.0, 4: 2.19, 8: 2.0}) == 2
    assert autotune.choose(2, {1: 1.0, 2: 2.0, 4: 2.21, 8: 2.3}) == 8  # then the fastest
    assert autotune.choose(2, {1: 3.0, 2: 2.0}) == 1


def test_a_measurement_is_cached_and_read_back(tuning):
    fake = FakeTimer(dict.fromkeys(ladder(), 1.0) | {ladder()[-1]: 2.0})
    batch, source = autotune.default_batch(MODEL, 64, CPU, 256, timer=fake)
    # the rule's batch first, every candidate once, and the rule again before another wins
    assert fake.calls == [rule(), *[c for c in ladder() if c != rule()], rule()]
    assert batch == ladder()[-1]
    assert source.startswith("autotuned, measured now")
    entries = json.loads((tuning / "batch.json").read_text())["entries"]
    (entry,) = entries.values()
    assert entry["per_device"] == ladder()[-1]
    assert entry["machine"] == machine.fingerprint()
    assert entry["rule_per_device"] == rule()
    # a later run reads it: no measurement
    again = FakeTimer({})
    assert autotune.default_batch(MODEL, 64, CPU, 256, timer=again)[0] == batch
    assert again.calls == []
    # fewer samples than the choice: it would not run as measured, so the rule's
    few, source = autotune.default_batch(MODEL, 3, CPU, 256, timer=again)
    assert few == min(rule(samples=3), 3)
    assert few == 3 or "would not run as measured with 3 samples" in source
    # another configuration (chunk, model) is measured on its own
    other = FakeTimer(dict.fromkeys(ladder(), 1.0))
    assert autotune.default_batch(MODEL, 64, CPU, 128, timer=other)[0] == rule()
    assert len(other.calls) == len(ladder())
    assert len(autotune.read_cache()) == 2
    assert autotune.clear_cache()
    assert autotune.read_cache() == {}
    assert not autotune.clear_cache()


def test_the_switches_skip_it(tuning, monkeypatch):
    fake = FakeTimer({})
    monkeypatch.setenv("JAXSHEAR_AUTOTUNE", "0")
    batch, source = autotune.default_batch(MODEL, 64, CPU, 256, timer=fake)
    assert (batch, fake.calls) == (rule(), [])
    assert "autotuning off" in source
    monkeypatch.setenv("JAXSHEAR_AUTOTUNE", "1")
    # the rule's batch already holds every sample: nothing to choose
    batch, source = autotune.default_batch(MODEL, rule(), CPU, 256, timer=fake)
    assert (batch, fake.calls) == (rule(), [])
    assert source == "the L2 rule: it holds every sample"
    # an explicit batch size: no default to choose
    scene = jaxshear.Scene(sizes=[16], samples=8, steps=4)
    sizes = autotuned(scene, plan(scene, batch_size=2), batch_size=2)
    assert [p["batch"] for p in sizes] == [2]
    assert sizes[0]["batch_source"] == "given (batch_size)"
    assert not (tuning / "batch.json").exists()


def test_a_short_run_keeps_the_rule_unless_a_choice_is_cached(tuning):
    fake = FakeTimer(dict.fromkeys(ladder(), 1.0) | {ladder()[-1]: 2.0})
    steps = int(autotune.MIN_WORK // (64 * MODEL.lattice.n_cells)) - 1
    batch, source = autotune.default_batch(MODEL, 64, CPU, 256, timer=fake, steps=steps)
    assert (batch, fake.calls) == (rule(), [])
    assert "does not pay a measurement" in source
    long = autotune.default_batch(MODEL, 64, CPU, 256, timer=fake, steps=100 * steps)[0]
    assert long == ladder()[-1]
    assert fake.calls  # measured, and cached: a short run now takes the choice
    assert autotune.default_batch(MODEL, 64, CPU, 256, timer=fake, steps=steps)[0] == long


def test_only_a_batch_that_the_samples_run_as_measured_replaces_the_rule(tuning):
    """A run evens its batches: 9 samples with a default of 8 run as 2 batches of 5, a
    batch nobody measured; then the best candidate that runs as measured (or the rule's)."""
    top = ladder()[-1]
    fake = FakeTimer(dict.fromkeys(ladder(), 1.0) | {top: 3.0, ladder()[-2]: 2.0})
    autotune.default_batch(MODEL, 64, CPU, 256, timer=fake)  # measured: top wins
    samples = top + 1  # two batches of about half of top
    assert autotune.even_batch(top, samples) != top
    batch, source = autotune.default_batch(MODEL, samples, CPU, 256, timer=FakeTimer({}))
    second = ladder()[-2]
    expected = second if autotune.even_batch(second, samples) == second else rule(samples=samples)
    assert batch == expected
    assert f"{top} per device would not run as measured with {samples} samples" in source


def test_a_memory_budget_bounds_the_candidates(tuning):
    from jaxshear.ensemble.memory import device_bytes

    budget = device_bytes(MODEL, 2, 256, 1)  # room for about two samples
    most = autotune.largest_batch(MODEL, budget, 256, 1)
    assert 2 <= most < 8
    fake = FakeTimer(dict.fromkeys(range(1, 9), 1.0) | {most: 5.0})
    batch, _ = autotune.default_batch(MODEL, 64, CPU, 256, budget, timer=fake)
    assert fake.calls
    assert max(fake.calls) <= most
    assert batch <= most


def test_a_broken_cache_is_measured_again_and_replaced(tuning):
    tuning.mkdir(parents=True)
    (tuning / "batch.json").write_text("{ not json")
    assert autotune.read_cache() == {}
    fake = FakeTimer(dict.fromkeys(ladder(), 1.0))
    autotune.default_batch(MODEL, 64, CPU, 256, timer=fake)
    assert len(autotune.read_cache()) == 1
    assert not list(tuning.glob(".batch.*.tmp"))  # no temporary left behind


def test_concurrent_runs_measure_once(tuning):
    fake = FakeTimer(dict.fromkeys(ladder(), 1.0), delay=0.05)
    results = []

    def run():
        results.append(autotune.default_batch(MODEL, 64, CPU, 256, timer=fake))

    threads = [threading.Thread(target=run) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(fake.calls) == ladder()  # one measurement, the others read it
    assert len({b for b, _ in results}) == 1
    assert sum("measured now" in s for _, s in results) == 1


def test_the_host_loop_timer_and_a_run_that_says_where_its_batch_came_from(tuning, monkeypatch):
    model = jaxshear.model("square", "site", 8)
    rate = time_batch(model, 16, CPU, 2, repeats=2, seconds=0.01)
    assert np.isfinite(rate)
    assert rate > 0
    # a cache that holds one sample: the rule gives 1 per device, the candidates 1..8
    small = int(working_set_bytes(model, 16) / 0.75 * 1.5)
    monkeypatch.setattr(autotune, "batch_cache_bytes", lambda devices: small)
    monkeypatch.setattr(autotune, "MIN_WORK", 0)  # this tiny run is worth measuring here
    scene = jaxshear.Scene(sizes=[8], samples=12, steps=40, seed=3)
    lines = []
    ds = jaxshear.run(scene, write=False, log=lines.append, execution=jaxshear.Execution(chunk=16))
    plan_line = next(line for line in lines if line.startswith("size 8: 12 samples"))
    assert "(autotuned, measured now" in plan_line, plan_line
    assert "cut to" not in plan_line  # evened, not cut for memory
    assert len(autotune.read_cache()) == 1
    one = jaxshear.run(scene, write=False, execution=jaxshear.Execution(chunk=16, batch_size=1))
    for name in ds.data_vars:
        np.testing.assert_array_equal(ds[name].values, one[name].values, err_msg=name)


def test_the_cache_command_lists_and_clears(tuning, capsys):
    from jaxshear.cli import main

    fake = FakeTimer(dict.fromkeys(ladder(), 1.0))
    autotune.default_batch(MODEL, 64, CPU, 256, timer=fake)
    assert main(["cache"]) == 0
    out = capsys.readouterr().out
    assert "1 measured configuration(s)" in out
    assert "square site 256 exact, chunk 256" in out
    assert main(["cache", "--clear"]) == 0
    assert capsys.readouterr().out.startswith("removed")
    assert autotune.read_cache() == {}
