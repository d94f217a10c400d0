"""The energy gap between competing paths, which sets the range of temperatures of the
finite-temperature scenes (issue 17).

    python experiments/temperature/gaps.py              # -> results/gaps.json
    python experiments/temperature/gaps.py --out F

For square-site fields of N x N sites, the gap is the summed density of the best path
that ends at least N/4 rows (periodic distance) from the ground state's end, minus the
ground state's: the cost of the cheapest path that is essentially another path. It is
computed by a plain NumPy min-plus sweep (the last column's front: the minimal energy of
a path ending at every row), independent of the library's engine, whose ground-state
energy it is checked against. Two kinds of field: uniform on [0, 1) (t = 0) and the
field of the model after t = 100 N steps (T = 0, seed as in the scenes, from
jaxshear.simulate), where the band has organised its surroundings.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import jaxshear

HERE = Path(__file__).resolve().parent
SIZES = {64: 16, 128: 16, 256: 8}  # N: samples (those of the scenes)
AGED = 100  # t / N of the aged fields
SEED = 1703


def last_front(field: np.ndarray) -> np.ndarray:
    """(samples, W): the minimal summed density of a path ending at each row of the last
    column (square lattice, steps -1, 0, +1, periodic in y). field: (samples, L, W)."""
    f = field[:, 0].astype(np.float64)
    for x in range(1, field.shape[1]):
        f = field[:, x] + np.minimum(np.minimum(np.roll(f, 1, axis=1), f), np.roll(f, -1, axis=1))
    return f


def gaps(field: np.ndarray) -> np.ndarray:
    """Per sample: min over end rows at periodic distance >= W/4 from the ground state's
    end of the front, minus the ground state's energy."""
    front = last_front(field)
    w = front.shape[1]
    end = np.argmin(front, axis=1)
    rows = np.arange(w)
    dist = np.abs(rows[None, :] - end[:, None])
    dist = np.minimum(dist, w - dist)
    far = np.where(dist >= w // 4, front, np.inf)
    return np.min(far, axis=1) - front[np.arange(front.shape[0]), end]


def aged_fields(n: int, samples: int) -> np.ndarray:
    """The fields of ``samples`` samples of the model at t = 100 N (T = 0, seed SEED)."""
    t = AGED * n
    res = jaxshear.simulate(
        jaxshear.model("square", "site", n, observables=["mean_density"]),
        samples=samples,
        steps=t,
        seed=SEED,
        record=jaxshear.Record(snapshot_steps=[t], snapshot_samples=list(range(samples))),
    )
    return np.asarray(res.snapshots[:, 0])


def summary(values: np.ndarray) -> dict:
    q1, med, q3 = np.quantile(values, [0.25, 0.5, 0.75])
    return {
        "median": float(med),
        "quartiles": [float(q1), float(q3)],
        "samples": int(values.size),
        "values": [float(v) for v in values],
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE / "results" / "gaps.json")
    args = p.parse_args(argv)
    rng = np.random.default_rng(SEED)
    out = {"rule": "best path ending >= N/4 rows from the ground state's end, minus it"}
    for n, samples in SIZES.items():
        uniform = rng.random((samples, n, n))
        aged = aged_fields(n, samples)
        for field in (uniform[:1], aged[:1]):  # the NumPy sweep against the library's
            want = jaxshear.find_band(field[0]).energy
            got = float(np.min(last_front(field)))
            if not np.isclose(got, want, rtol=1e-12, atol=0):
                raise SystemExit(f"N = {n}: NumPy ground state {got} != find_band's {want}")
        out[str(n)] = {"uniform": summary(gaps(uniform)), f"aged_{AGED}N": summary(gaps(aged))}
        u, a = out[str(n)]["uniform"]["median"], out[str(n)][f"aged_{AGED}N"]["median"]
        print(f"N = {n}: median gap {u:.3f} (uniform), {a:.3f} (t = {AGED} N)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
