"""The benchmark's baselines (experiments/baselines.py) find jaxshear's bands: rows, step
indices and energies of random, tie-heavy and constant fields on every lattice and
disorder, odd sizes included, and their steps refresh exactly the band's cells."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "experiments"))
import baselines

# small lattices (quick): the smallest, odd lengths and widths, a larger one
SIZES = {"square": ((2, 3), (7, 5), (12, 9)), "tilted": ((2, 4), (7, 6), (12, 10))}


@pytest.mark.parametrize(("lattice", "disorder"), baselines.VARIANTS)
def test_numpy_baseline(lattice, disorder):
    baselines.check_baseline(lattice, disorder, sizes=SIZES[lattice])


@pytest.fixture(scope="module")
def numba_kernels():
    pytest.importorskip(
        "numba", reason="numba is a benchmark-only extra (pip install -e '.[bench]')"
    )
    return baselines.make_numba_kernels()


@pytest.mark.parametrize(("lattice", "disorder"), baselines.VARIANTS)
def test_numba_baseline(lattice, disorder, numba_kernels):
    kernels = numba_kernels[lattice, disorder]
    baselines.check_baseline(lattice, disorder, kernels, sizes=SIZES[lattice])
