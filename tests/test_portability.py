"""The reproducibility contract across instruction sets (docs/randomness.md,
"Reproducibility"): integer and min-plus arithmetic give the same bits on every ISA; the
Gibbs band's float exp and log (T > 0) the same bits on one ISA level and jaxlib, for any
batch, and on another level the same trajectories until they part.

One machine compiles for a lower ISA level with ``--xla_cpu_max_isa`` (XLA reads it when
JAX starts: each setting runs in a process of its own). Each test first checks that the
two settings really compile differently (an unknown value only warns, and one above the
host's acts as the host's), so that a flag that stops working cannot make these checks
pass by comparing a machine with itself."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import USER_XLA_FLAGS, python

from jaxshear.core import machine

ROOT = Path(__file__).resolve().parent.parent
HOST = machine.host_isa()
LOW = "AVX"  # no FMA, 8-lane float32: another exp, log and multiply-add than AVX2 and up
CAN = HOST in machine.LEVEL_NAMES and machine.LEVEL_NAMES.index(HOST) >= 2

needs_two_isas = pytest.mark.skipif(
    not CAN, reason=f"the host's ISA ({HOST}) has no level above {LOW} to compare with"
)


def child(tmp_path, isa: str) -> dict:
    """tests/isa_child.py's output in a process compiling for ``isa``, with the XLA_FLAGS
    of this process otherwise (the same optimisation level: only the ISA differs)."""
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_cpu_max_isa={isa}".strip()
    out = tmp_path / f"{isa}.json"
    done = python(Path(__file__).with_name("isa_child.py"), out, XLA_FLAGS=flags, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(out.read_text())


def test_the_isa_level_follows_the_host_and_the_flag():
    assert machine.host_isa({"sse4_2", "avx"}) == "AVX"
    assert machine.host_isa({"sse4_2", "avx", "avx2", "fma"}) == "AVX2"
    assert machine.host_isa({"sse4_2", "avx", "avx2"}) == "AVX"  # AVX2 needs FMA too
    flags512 = {"sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512dq", "avx512vl"}
    assert machine.host_isa(flags512) == "AVX512"
    assert machine.host_isa(set()) == "unknown"
    assert machine.max_isa_flag("--a=1 --xla_cpu_max_isa=AVX --b") == "AVX"
    assert machine.max_isa_flag("--xla_cpu_max_isa=AVX --xla_cpu_max_isa=SSE4_2") == "SSE4_2"
    assert machine.max_isa_flag("") is None
    assert machine.effective_isa("AVX2", "AVX") == "AVX"
    assert machine.effective_isa("AVX2", "avx512") == "AVX2"  # above the host: the host's
    assert machine.effective_isa("AVX2", "BOGUS") == "AVX2"  # unknown: XLA only warns
    assert machine.effective_isa("aarch64", "AVX") == "aarch64"


@needs_two_isas
def test_integer_and_min_plus_bits_are_the_same_on_two_isas_and_gibbs_runs_start_alike(
    tmp_path,
):
    import isa_child

    high, low = json.loads(json.dumps(isa_child.collect())), child(tmp_path, LOW)
    assert (high["isa"], low["isa"]) == (HOST, LOW)
    # the two settings compile differently: float32 exp and log give other bits
    assert high["exp"] != low["exp"]
    assert high["log"] != low["log"]
    # integer and min-plus arithmetic: the same bits
    for name in ("exact", "float32"):
        for k, v in high[name].items():
            np.testing.assert_array_equal(np.asarray(v), np.asarray(low[name][k]), err_msg=k)
    # T > 0: across the two, the trajectories agree at their first point (where a draw
    # differs later they part, which the committed-results check then judges
    # statistically), with values at the same points
    for name in high["gibbs"]:
        a, b = np.asarray(high["gibbs"][name]), np.asarray(low["gibbs"][name])
        assert a.shape == b.shape
        np.testing.assert_array_equal(a[:, 0], b[:, 0], err_msg=name)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=name)


@needs_two_isas
@pytest.mark.extended  # the default suite runs T > 0 on two ISA levels above
def test_a_committed_t_positive_result_checks_on_a_lower_isa():
    """The committed-results check of a T > 0 file with XLA's default optimisation (as
    tests/test_optimised.py runs it) on a lower ISA level: bit for bit up to where the
    trajectories part and statistically after (it says which)."""
    flags = f"{USER_XLA_FLAGS} --xla_cpu_max_isa={LOW}"
    done = python(
        "-m",
        "pytest",
        "-q",
        "-p",
        "no:cacheprovider",
        "tests/test_committed_results.py",
        "-k",
        "follows_from_its_scene and paired_T0p1.nc",
        cwd=ROOT,
        XLA_FLAGS=flags.strip(),
        JAXSHEAR_TEST_OPTIMISED="1",
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "temperature/results/paired_T0p1.nc: bit for bit" in done.stdout, done.stdout[-3000:]
    assert "optimization_level" not in done.stdout
    assert "1 passed" in done.stdout
