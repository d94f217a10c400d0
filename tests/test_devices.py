"""Samples split over several devices give bit-identical results (2 virtual CPU devices)."""

import os
import textwrap

import jax
import numpy as np
import pytest
from conftest import USER_XLA_FLAGS, python

import jaxshear

# One process with 2 CPU devices runs every case on one device and split over both, and
# saves the arrays of each (bitwise, NaN included) with the device counts.
SCRIPT = textwrap.dedent("""
    import sys
    import jaxshear
    jaxshear.use_cpu_cores(2)
    import jax, numpy as np
    out = {"process/devices": np.array(jax.device_count())}
    two_level = np.random.default_rng(0).integers(0, 2, size=(5, 11, 8)) / 2 + 0.1
    for lattice, disorder, mode, field in [("square", "site", "exact", None),
                                           ("tilted", "bond", "exact", None),
                                           ("square", "bond", "float32", None),
                                           ("square", "site", "exact", two_level),
                                           ("hierarchical", "bond", "exact", None)]:
        length = 8 if lattice == "hierarchical" else 11
        for split, devices in [("one", jax.devices()[:1]), ("two", None)]:
            model = jaxshear.model(lattice, disorder, length=length, width=8, arithmetic=mode)
            res = jaxshear.simulate(model, samples=5, steps=70, seed=3, initial_field=field,
                                    record=jaxshear.Record(snapshot_steps=[9], final=True),
                                    execution=jaxshear.Execution(batch_size=3, devices=devices))
            key = f"{split}/{lattice}-{disorder}-{mode}-{field is None}"
            for part in ("values", "window"):
                for name, v in getattr(res, part).items():
                    out[f"{key}/{part}/{name}"] = v
            out[f"{key}/final"] = res.final_levels
            out[f"{key}/snap"] = res.snapshots
            out[f"{key}/devices"] = np.array(res.info["devices"])
    np.savez(sys.argv[1], **out)
""")


@pytest.mark.extended  # 21 s; two devices against one: tests/test_aging.py and test_dask.py
def test_two_devices_are_bit_identical_to_one_with_uneven_samples(tmp_path):
    """... with XLA's default optimisations, as the kernels users run; and those bits are
    the ones of the suite's own process, which compiles without LLVM's optimisations
    (conftest.QUICK_COMPILE)."""
    proc = python("-c", SCRIPT, tmp_path / "out.npz", timeout=600, XLA_FLAGS=USER_XLA_FLAGS)
    assert proc.returncode == 0, proc.stderr
    with np.load(tmp_path / "out.npz") as f:
        arrays = dict(f)
    assert arrays.pop("process/devices") == 2
    one = {k.removeprefix("one/"): v for k, v in arrays.items() if k.startswith("one/")}
    two = {k.removeprefix("two/"): v for k, v in arrays.items() if k.startswith("two/")}
    assert len(one) + len(two) == len(arrays)
    assert sorted(one) == sorted(two)
    assert len([k for k in one if k.endswith("/devices")]) == 5
    for key in sorted(one):
        if key.endswith("/devices"):
            assert one[key] == 1, key
            assert two[key] == 2, key
        else:
            np.testing.assert_array_equal(one[key], two[key], err_msg=key)
    # the same cases compiled here (unoptimised, one device): the same bits
    assert "xla_backend_optimization_level=0" in os.environ["XLA_FLAGS"]
    for lattice, disorder, mode in [("square", "site", "exact"), ("square", "bond", "float32")]:
        res = jaxshear.simulate(
            jaxshear.model(lattice, disorder, length=11, width=8, arithmetic=mode),
            samples=5,
            steps=70,
            seed=3,
            record=jaxshear.Record(snapshot_steps=[9], final=True),
            execution=jaxshear.Execution(batch_size=3, devices=jax.devices()[:1]),
        )
        key = f"{lattice}-{disorder}-{mode}-True"
        for part in ("values", "window"):
            for name, v in getattr(res, part).items():
                np.testing.assert_array_equal(v, one[f"{key}/{part}/{name}"], err_msg=name)
        np.testing.assert_array_equal(res.final_levels, one[f"{key}/final"])


def test_the_numerical_core_imports_without_xarray_netcdf_or_plotting():
    """... and a process that asks for one CPU core gets one device."""
    code = (
        "import sys, jax, jaxshear; jaxshear.use_cpu_cores(1); "
        "jaxshear.simulate(jaxshear.model('square', 'site', 8), steps=3); "
        "print(jax.device_count(), "
        "sorted(m for m in ('xarray', 'netCDF4', 'matplotlib', 'tomli_w') if m in sys.modules))"
    )
    proc = python("-c", code)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "1 []"


def test_default_xla_flags_join_the_users():
    from jaxshear.core.devices import SMALL_WHILE_LOOP_BYTES, with_default_xla_flags

    option = f"xla_cpu_small_while_loop_byte_threshold={SMALL_WHILE_LOOP_BYTES}"
    assert with_default_xla_flags("") == f"--xla_backend_extra_options={option}"
    assert with_default_xla_flags("--xla_cpu_enable_fast_math=false") == (
        f"--xla_cpu_enable_fast_math=false --xla_backend_extra_options={option}"
    )
    assert with_default_xla_flags("--xla_backend_extra_options=a=1 --x=2") == (
        f"--xla_backend_extra_options=a=1,{option} --x=2"
    )
    own = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=0"
    assert with_default_xla_flags(own) == own  # the user's threshold is kept


FLAGS_SCRIPT = textwrap.dedent("""
    import os, sys
    import jaxshear
    import numpy as np
    out = {"flags": np.array(os.environ["XLA_FLAGS"])}
    for lattice, disorder, mode, n in [("square", "site", "exact", 32),
                                       ("tilted", "bond", "float32", 16),
                                       ("hierarchical", "bond", "exact", 16)]:
        res = jaxshear.simulate(jaxshear.model(lattice, disorder, n, arithmetic=mode),
                                samples=4, steps=40, seed=2,
                                record=jaxshear.Record(final=True),
                                execution=jaxshear.Execution(batch_size=2))
        for name, v in res.values.items():
            out[f"{lattice}-{disorder}/{name}"] = v
        out[f"{lattice}-{disorder}/final"] = res.final_levels
    np.savez(sys.argv[1], **out)
""")


@pytest.mark.extended
def test_results_are_bit_identical_with_and_without_loop_hoisting(tmp_path):
    """jaxshear's default XLA flags (added at import to the user's) change speed only: a
    process that never hoists a while loop (threshold 0) gives the same bits."""
    runs = {}
    for name, flags in [
        ("default", "--xla_cpu_enable_fast_math=false"),
        ("never", "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=0"),
    ]:
        proc = python("-c", FLAGS_SCRIPT, tmp_path / f"{name}.npz", XLA_FLAGS=flags)
        assert proc.returncode == 0, proc.stderr
        with np.load(tmp_path / f"{name}.npz") as f:
            runs[name] = dict(f)
    flags = str(runs["default"].pop("flags"))
    assert flags.startswith("--xla_cpu_enable_fast_math=false ")  # the user's flag is kept
    from jaxshear.core.devices import SMALL_WHILE_LOOP_BYTES

    assert f"xla_cpu_small_while_loop_byte_threshold={SMALL_WHILE_LOOP_BYTES}" in flags
    assert "threshold=0" in str(runs["never"].pop("flags"))
    assert sorted(runs["default"]) == sorted(runs["never"])
    for key, value in runs["default"].items():
        np.testing.assert_array_equal(value, runs["never"][key], err_msg=key)
