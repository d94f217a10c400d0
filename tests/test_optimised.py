"""The modules of conftest.OPTIMISED_MODULES, run in a pytest process of their own that
compiles with XLA's default optimisation (as users run): their default checks here, their
extended ones in the extended pass. Their comparisons of the committed
results are relayed to this run's summary."""

import pytest
from conftest import OPTIMISED_MODULES, USER_XLA_FLAGS, python

SUMMARY = "committed results: how the reruns compared"


@pytest.mark.parametrize(
    ("module", "marks"),
    [
        *((m, "not extended") for m in OPTIMISED_MODULES),
        *(pytest.param(m, "extended", marks=pytest.mark.extended) for m in OPTIMISED_MODULES),
    ],
)
def test_a_module_passes_compiled_as_users_compile(module, marks, request, record_property):
    done = python(
        "-m",
        "pytest",
        "-q",
        "-ra",
        "-p",
        "no:cacheprovider",
        f"tests/{module}",
        "-m",
        marks,
        cwd=request.config.rootpath,
        XLA_FLAGS=USER_XLA_FLAGS,
        JAXSHEAR_TEST_OPTIMISED="1",
        timeout=1800,
    )
    out = done.stdout
    if done.returncode == 5:  # no test of this module under this marker expression
        return
    assert done.returncode == 0, out[-4000:] + done.stderr[-2000:]
    assert " passed" in out.strip().splitlines()[-1], out[-2000:]
    if SUMMARY in out:
        section = out.split(SUMMARY, 1)[1].split("\n=")[0]
        for line in section.strip("= \n").splitlines():
            if ".nc: " in line:  # one line per file, then pytest's own
                record_property("committed_result", line.strip())
