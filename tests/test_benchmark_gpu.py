"""The GPU preset of the benchmark (experiments/benchmark_gpu.py) runs, in its tiny form on
CPU: every XLA setting in a child process of its own, with the caller's XLA_FLAGS, the
setting's and jaxshear's combined (XLA refuses a malformed flag: the child would fail), a
sample count over the memory limit skipped with its reason, the initial state built in
pieces, and no file I/O imported."""

import json
import sys
from pathlib import Path

import jax
import numpy as np
import pytest
from conftest import QUICK_COMPILE, python, subprocess_env

import jaxshear
from jaxshear.core.devices import SMALL_WHILE_LOOP_OPTION
from jaxshear.ensemble import kernels

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "experiments" / "benchmark_gpu.py"
sys.path.insert(0, str(SCRIPT.parent))
import benchmark_gpu  # noqa: E402

IO = ("xarray", "netCDF4", "h5netcdf", "matplotlib", "jaxshear.files.io", "jaxshear.files.plots")


@pytest.mark.extended  # 15 s; the preset's imports and options are checked in the default pass
def test_tiny_preset_runs_every_setting(tmp_path):
    out = tmp_path / "gpu.json"
    # 128 KiB: N = 16 with 2 and 4 samples fits (4 in two pieces), 4096 samples do not
    proc = python(
        SCRIPT,
        "--tiny",
        "--samples",
        "2",
        "4",
        "4096",
        "--memory-limit",
        "131072",
        "--json",
        out,
        cwd=tmp_path,
        PYTHONPATH=str(ROOT),
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert doc["meta"]["preset"] == "gpu-tiny"
    assert doc["meta"]["io_modules"] == []
    assert set(doc["settings"]) == {"default", "while", "while_unroll"}
    for setting, res in doc["settings"].items():
        assert res["returncode"] == 0, res["stderr_tail"]
        meta = res["meta"]
        assert meta["setting"] == setting
        assert meta["io_modules"] == []
        assert meta["backend"] == "cpu"
        assert meta["memory_limit_bytes"] == 131072
        # the caller's flags, then the setting's, and jaxshear's option once (this test
        # process imported jaxshear: its option is among the caller's already)
        flags = meta["xla_flags"].split()
        caller = subprocess_env()["XLA_FLAGS"].split()
        assert QUICK_COMPILE in caller
        setting_flags = benchmark_gpu.SETTINGS[setting].split()
        assert flags[: len(caller) + len(setting_flags)] == caller + setting_flags
        assert sum(SMALL_WHILE_LOOP_OPTION in f for f in flags) == 1
    rows = {(r["setting"], r["samples"]): r for r in doc["rows"]}
    assert len(rows) == len(doc["rows"]) == 9
    for setting in doc["settings"]:
        big = rows[setting, 4096]
        assert big["status"] == "skipped"
        assert "more than the 128.0 KiB limit" in big["reason"]
        for samples, pieces in ((2, 1), (4, 2)):
            r = rows[setting, samples]
            assert r["status"] == "ok", r
            assert r["N"] == 16
            assert r["init_pieces"] == pieces
            assert r["cell_updates_per_s"] > 0
            assert r["step_s"] > 0
            assert r["compile_s"] > 0
            assert 0.5 < r["bytes_per_sample"] / r["estimate_bytes_per_sample"] < 2
            assert r["command_buffers"] == 0  # CPU: no command buffers
            assert r["whiles"] > 0  # the chunk's loops, seen in its HLO
            assert r["checksums_agree"] is True
    for samples in (2, 4):
        assert len({rows[s, samples]["checksum"] for s in doc["settings"]}) == 1


def test_the_preset_starts_no_jax_and_imports_no_file_io():
    code = (
        f"import sys; sys.path.insert(0, {str(SCRIPT.parent)!r}); import benchmark_gpu; "
        "benchmark_gpu.parse(['--tiny']); parent = 'jax' in sys.modules; "
        "import jaxshear; from jaxshear import dynamics; "
        "from jaxshear.ensemble import kernels, memory; "
        f"print(parent, sorted(m for m in {IO!r} if m in sys.modules))"
    )
    proc = python("-c", code, PYTHONPATH=str(ROOT))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False []"


def test_child_flags_follow_the_callers(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_dump_to=x")
    env = benchmark_gpu.child_env("while_unroll")
    assert env["XLA_FLAGS"] == (
        "--xla_dump_to=x --xla_gpu_enable_command_buffer=+WHILE "
        "--xla_gpu_command_buffer_unroll_loops=true"
    )
    monkeypatch.delenv("XLA_FLAGS")
    assert benchmark_gpu.child_env("default")["XLA_FLAGS"] == ""


def test_initial_state_in_pieces_is_the_one_of_one_call():
    model = jaxshear.model("square", "site", 12, bits=20)
    ks = kernels.kernels(model, 8, tuple(jax.devices()))
    with jax.enable_x64(True):
        whole = benchmark_gpu.initial_state(model, ks, 6, 1)
        for pieces in (2, 3, 6):
            parts = benchmark_gpu.initial_state(model, ks, 6, pieces)
            for a, b in zip(jax.tree.leaves(whole), jax.tree.leaves(parts), strict=True):
                assert a.dtype == b.dtype
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert benchmark_gpu.pieces_for(6, None) == 1
    assert benchmark_gpu.pieces_for(6, 2.5) == 3
    assert benchmark_gpu.pieces_for(6, 0.1) == 6
    assert benchmark_gpu.pieces_for(8, 3) == 4  # a divisor: 8 in 4 pieces of 2


def test_hlo_counts_find_command_buffers_and_their_loops():
    text = "\n".join(
        [
            "HloModule m",
            "%body (p: s32[]) -> s32[] {",
            "  ROOT %w = s32[] while(%p), condition=%c, body=%b",
            "}",
            "%command_buffer.2 (p: s32[]) -> s32[] {",
            "  ROOT %w.1 = s32[] while(%p), condition=%c, body=%b",
            "}",
            "ENTRY %main (p: s32[]) -> s32[] {",
            "  ROOT %call = s32[] call(%p), to_apply=%command_buffer.2",
            "}",
        ]
    )
    assert benchmark_gpu.hlo_counts(text) == {
        "command_buffers": 1,
        "whiles": 2,
        "whiles_in_command_buffers": 1,
    }
