"""Golden files: every data variable and coordinate of small runs of every lattice,
disorder, mode, objective, end condition and law is bitwise equal to the results committed
in tests/golden/ (written by ``python tests/golden/scenes.py`` before the redesign of the
model, step and registry), also when the run is resumed, split and merged, or batched and
chunked differently. Attributes must be equal too, apart from when and with what versions
a file was made."""

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import StopAfter

import jaxshear
from jaxshear.runs.merging import merge
from jaxshear.runs.runner import Checkpointing, run

GOLDEN = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN))
from scenes import SCENES, scene  # noqa: E402

# attributes that say when, where and with which versions a file was made
MADE = {
    "created",
    "date_created",
    "date_modified",
    "history",
    "source",
    "git_commit",
    "device_count",
    "jaxshear_version",
    "product_version",
    "jax_version",
    "jaxlib_version",
    # the machine, and what the bits depend on (docs/randomness.md, "Reproducibility"):
    # written since the golden files were
    "xla_cpu_isa",
    "cpu_model",
    "bits_depend_on",
    "merged_from",
    "partial",
}


def assert_golden(ds, name: str):
    golden = jaxshear.open_result(GOLDEN / f"{name}.nc")
    assert sorted(ds.variables) == sorted(golden.variables)
    for var in golden.variables:
        np.testing.assert_array_equal(ds[var].values, golden[var].values, err_msg=var)
        assert ds[var].dtype == golden[var].dtype, var
        assert ds[var].dims == golden[var].dims, var
        assert ds[var].attrs == golden[var].attrs, var
    for key in (set(ds.attrs) | set(golden.attrs)) - MADE:
        assert ds.attrs.get(key) == golden.attrs.get(key), key


@pytest.mark.parametrize("name", sorted(SCENES))
def test_a_run_equals_its_golden_file(name):
    assert_golden(run(scene(name), write=False), name)


@pytest.mark.parametrize(
    "name",
    ["square_site_exact", pytest.param("tilted_bond_fixed_ends", marks=pytest.mark.extended)],
)
def test_other_batches_and_chunks_equal_the_golden_file(name):
    assert_golden(
        run(scene(name), write=False, execution=jaxshear.Execution(batch_size=1, chunk=7)), name
    )


@pytest.mark.parametrize("name", ["square_site_exact", "hierarchical_b2s2"])
def test_a_stopped_and_resumed_run_equals_the_golden_file(tmp_path, name):
    out = tmp_path / f"{name}.nc"
    kw = {"output": out}  # the kernels of the plain run: no compilation
    ck = Checkpointing(every_chunks=1)
    partial = run(scene(name), checkpoint=ck, stop=StopAfter(1), **kw)
    assert partial.attrs["partial"] == 1
    assert_golden(run(scene(name), checkpoint=ck, resume=True, **kw), name)
    assert_golden(jaxshear.open_result(out), name)


def test_split_and_merged_parts_equal_the_golden_file(tmp_path):
    name = "square_site_exact"
    parts = []
    for a, b in [(0, 1), (1, 3)]:
        path = tmp_path / f"part{a}.nc"
        # chunks of 7 steps: the part of one sample runs the kernels compiled for the
        # other batches and chunks above
        run(scene(name), output=path, samples=(a, b), execution=jaxshear.Execution(chunk=7))
        parts.append(path)
    assert_golden(merge(parts), name)
