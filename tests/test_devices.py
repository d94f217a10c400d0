"""Samples split over several devices give bit-identical results (2 virtual CPU devices)."""

import json
import subprocess
import sys
import textwrap

import numpy as np

SCRIPT = textwrap.dedent("""
    import json, sys
    import jaxshear
    jaxshear.use_cpu_cores(int(sys.argv[1]))
    import jax, numpy as np
    out = {"devices": jax.device_count()}
    two_level = np.random.default_rng(0).integers(0, 2, size=(5, 11, 8)) / 2 + 0.1
    for lattice, disorder, mode, field in [("square", "site", "exact", None),
                                           ("tilted", "bond", "exact", None),
                                           ("square", "bond", "float32", None),
                                           ("square", "site", "exact", two_level),
                                           ("hierarchical", "bond", "exact", None)]:
        length = 8 if lattice == "hierarchical" else 11
        res = jaxshear.simulate(lattice, disorder, length=length, width=8, samples=5, steps=70,
                                seed=3, arithmetic=mode, batch_size=3, snapshot_steps=[9],
                                return_final=True, initial_field=field)
        out[f"{lattice}-{disorder}-{mode}-{field is None}"] = {
            "values": {k: np.nan_to_num(v, nan=-1).tolist() for k, v in res.values.items()},
            "window": {k: np.nan_to_num(v, nan=-1).tolist() for k, v in res.window.items()},
            "final": res.final_levels.tolist(),
            "snap": np.nan_to_num(res.snapshots, nan=-1).tolist(),
            "devices": res.info["devices"],
        }
    print(json.dumps(out))
""")


def run_with(devices):
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(devices)],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return json.loads(proc.stdout)


def test_two_devices_are_bit_identical_to_one_with_uneven_samples():
    one, two = run_with(1), run_with(2)
    assert one.pop("devices") == 1
    assert two.pop("devices") == 2
    for key in one:
        assert one[key].pop("devices") == 1
        assert two[key].pop("devices") == 2
        for part in ("values", "window"):
            for name in one[key][part]:
                np.testing.assert_array_equal(
                    np.array(one[key][part][name]), np.array(two[key][part][name]), err_msg=key
                )
        np.testing.assert_array_equal(np.array(one[key]["final"]), np.array(two[key]["final"]))
        np.testing.assert_array_equal(np.array(one[key]["snap"]), np.array(two[key]["snap"]))


def test_the_numerical_core_imports_without_xarray_netcdf_or_plotting():
    code = (
        "import sys, jaxshear; jaxshear.simulate('square', 'site', 8, steps=3); "
        "print(sorted(m for m in ('xarray', 'netCDF4', 'matplotlib', 'tomli_w') "
        "if m in sys.modules))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    assert proc.stdout.strip() == "[]"
