"""Where the old cells are (issue 28, study 5), by the plan of docs/plans.md (section 5):
the cells never refreshed, from the last-refresh snapshots: their clusters against cells
placed at random, their densities against the initial law (a cell never refreshed still
holds its initial density), the correlation of age and density, and the canyon of
density and of age around the band against the shuffled-field null.

python experiments/ages/analyze.py               # docs/ages/README.md
python experiments/ages/analyze.py --results DIR --docs DIR

Every number on the page is computed here from ``results/ages_N*.nc``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import jaxshear
from jaxshear import analysis as A
from jaxshear.analysis.report import CANNOT_DECIDE, NOT_SUPPORTED, SUPPORTED

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
import scenes  # noqa: E402  (the shared helpers of the experiments)
from scenes import timings_line  # noqa: E402

PLACEMENTS = 100  # random placements of the same number of cells: the cluster null
SEED = 28
SHUFFLES = 4
SIG = 3.0


def load(results: Path):
    out = {}
    for path in sorted(results.glob("ages_N*.nc")):
        ds = jaxshear.open_result(path)
        if ds.attrs.get("partial"):
            raise SystemExit(f"{path} is a partial result: finish run_all.py first")
        for n in ds["size"].values:
            out[int(n)] = ds
    if not out:
        raise SystemExit(f"{results}: no ages_N*.nc: run run_all.py first")
    return dict(sorted(out.items()))


def snapshots(ds, n):
    """(steps of the snapshots, densities (q, p, L, W), last-refresh steps (q, p, L, W))."""
    t = ds[f"snapshot_t_N{n}"].values
    return t, ds[f"snapshots_N{n}"].values.astype(float), ds[f"last_refresh_N{n}"].values


def cluster_test(mask, seed):
    """(largest, mean size) of the clusters of ``mask`` and of PLACEMENTS random placements
    of the same number of cells (the library's random-placement null, seeded per mask)."""
    sizes = A.cluster_sizes(mask)
    data = (sizes.max(), sizes.mean()) if sizes.size else (0, 0.0)
    return data, A.random_placement_null(mask, placements=PLACEMENTS, seed=seed)


def spearman(a, b):
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    return float(np.corrcoef(ra, rb)[0, 1])


def analyse(runs):
    out = {}
    for n, ds in runs.items():
        t, rho, last = snapshots(ds, n)
        for j, step in enumerate(t):
            never = last[:, j] == -1
            frac = float(never.mean())
            tests = [
                cluster_test(never[q], seed=SEED + 1000 * j + q) for q in range(never.shape[0])
            ]
            data = np.array([d for d, _ in tests])
            null = np.concatenate([nl for _, nl in tests])
            beyond = [bool(d[0] > nl[:, 0].max() or d[1] > nl[:, 1].max()) for d, nl in tests]
            within = [
                bool(d[0] <= np.quantile(nl[:, 0], 0.95) and d[1] <= np.quantile(nl[:, 1], 0.95))
                for d, nl in tests
            ]
            dens = rho[:, j][never]
            q = 1.0 - frac  # the quantile of the initial law above which a fraction f lies
            below = np.array(
                [np.mean(rho[s, j][never[s]] < q) for s in range(never.shape[0]) if never[s].any()]
            )
            age = np.where(last[:, j] >= 0, step - last[:, j], step)
            corr = np.array(
                [spearman(age[s].ravel(), rho[s, j].ravel()) for s in range(age.shape[0])]
            )
            profiles = []
            for s in range(rho.shape[0]):
                band = jaxshear.find_band(rho[s, j], "square", "site")
                off, dprof = A.band_profile(rho[s, j], band.rows)
                _, aprof = A.band_profile(age[s].astype(float), band.rows)
                profiles.append((off, dprof, aprof))
            canyon = A.shuffled_field_null(rho[:, j], shuffles=SHUFFLES, seed=SEED)
            out[(n, int(step))] = {
                "fraction": frac,
                "never_per_sample": never.reshape(never.shape[0], -1).sum(1),
                "clusters": (data, null, beyond, within),
                "density": (float(dens.mean()) if dens.size else np.nan, dens.size),
                "ks": _ks_uniform(dens),
                "below": A.mean_sem(below) if below.size > 1 else (np.nan, np.nan),
                "corr": A.mean_sem(corr),
                "profiles": profiles,
                "canyon": canyon,
            }
    return out


def _ks_uniform(x):
    """The Kolmogorov-Smirnov distance of ``x`` to the uniform law on [0, 1)."""
    if x.size == 0:
        return np.nan
    x = np.sort(x)
    k = np.arange(1, x.size + 1) / x.size
    return float(max(np.max(k - x), np.max(x - (k - 1 / x.size))))


def findings(r):
    F = []
    rows, regions, isolated = [], 0, 0
    for (n, t), v in r.items():
        data, null, beyond, within = v["clusters"]
        regions += sum(beyond)
        isolated += sum(within)
        rows.append(
            f"N = {n}, t = {t / n:g} N: never refreshed {v['fraction']:.3g}; largest cluster "
            f"{data[:, 0].mean():.3g} (null {null[:, 0].mean():.3g}, max {null[:, 0].max():.0f}), "
            f"mean size {data[:, 1].mean():.3g} (null {null[:, 1].mean():.3g}); beyond every "
            f"placement in {sum(beyond)} of {len(beyond)} samples"
        )
    total = sum(len(v["clusters"][2]) for v in r.values())
    verdict = (
        SUPPORTED if regions == total else NOT_SUPPORTED if isolated == total else CANNOT_DECIDE
    )
    means = [v["clusters"][0][:, 1].mean() for v in r.values()]
    largest = [v["clusters"][0][:, 0].mean() for v in r.values()]
    F.append(
        A.Finding(
            "The cells never refreshed form regions, not isolated cells (4-neighbour clusters "
            f"against {PLACEMENTS} random placements of as many cells)",
            "; ".join(rows),
            verdict,
            "regions in the plan's sense: clustered beyond every random placement; the "
            f"clusters stay small, of mean size {min(means):.3g}-{max(means):.3g} cells and the "
            f"largest {min(largest):.3g}-{max(largest):.3g} on average",
        )
    )
    rows, dense = [], []
    for (n, t), v in r.items():
        m, e = v["below"]
        rows.append(
            f"N = {n}, t = {t / n:g} N: mean density {v['density'][0]:.3g} over "
            f"{v['density'][1]} cells, KS distance to the initial law {v['ks']:.3g}, "
            f"fraction below the law's {1 - v['fraction']:.3g} quantile {A.fmt(m, e)}"
        )
        dense.append(np.isfinite(e) and abs(m) <= SIG * e)
    verdict = SUPPORTED if all(dense) else NOT_SUPPORTED if not any(dense) else CANNOT_DECIDE
    F.append(
        A.Finding(
            "The cells never refreshed are just the initially densest cells (every one of "
            "them above the initial law's quantile of their fraction)",
            "; ".join(rows),
            verdict,
            "a mix: a cell never refreshed holds its initial density, denser than the law's "
            "mean 0.5 but not only the densest",
        )
    )
    rows, pos, neg = [], [], []
    for (n, t), v in r.items():
        m, e = v["corr"]
        rows.append(f"N = {n}, t = {t / n:g} N: {A.fmt(m, e)}")
        pos.append(m - SIG * e > 0)
        neg.append(m + SIG * e < 0)
    F.append(
        A.Finding(
            "Older cells are denser (Spearman correlation of age and density over the cells, "
            "per sample)",
            "; ".join(rows),
            SUPPORTED if all(pos) else CANNOT_DECIDE if any(pos) else NOT_SUPPORTED,
            "the correlation is negative beyond 3 errors at every snapshot: the young cells "
            "beside the band are the densest, as the profiles below show"
            if all(neg)
            else "",
        )
    )
    rows, above, zs = [], [], []
    for (n, t), v in r.items():
        c = v["canyon"]
        rows.append(
            f"N = {n}, t = {t / n:g} N: near - far excess {A.fmt(c.excess, c.excess_err)} "
            f"against {A.fmt(c.null, c.null_err)} in shuffled fields (z = {c.z:.2g})"
        )
        above.append(c.z >= SIG)
        zs.append(c.z)
    F.append(
        A.Finding(
            "The band sits in a canyon of density beyond what a minimal path selects",
            "; ".join(rows),
            SUPPORTED
            if all(above)
            else CANNOT_DECIDE
            if any(above) or not all(np.isfinite(z) for z in zs)
            else NOT_SUPPORTED,
            "not supported needs z < 3 with a finite z at every snapshot",
        )
    )
    return F


def _snapshot_plan(r) -> dict:
    """{N: (snapshot steps, samples per snapshot)} of the analysed runs."""
    out = {}
    for (n, t), v in r.items():
        steps, _ = out.get(n, ([], 0))
        out[n] = ([*steps, t], len(v["clusters"][2]))
    return out


def write_page(r, docs: Path, results: Path) -> Path:
    lines = [
        "# Where the old cells are",
        "",
        "Written by `experiments/ages/analyze.py` from `experiments/ages/results/` by the "
        "plan committed before the runs ([docs/plans.md](../plans.md), section 5). Do not "
        "edit by hand.",
        "",
        A.findings_block(findings(r)),
        "",
        "## The runs and the changes of plan",
        "",
        "Square lattice, site disorder, uniform densities on [0, 1), N x N sites to "
        "t = 4000 N (16 samples per size); the snapshots hold each cell's density and the "
        "step of its last refresh (-1: never). The plan asked for snapshots at t/N = 10, "
        "100, 1000 and 4000 of every sample; to keep the committed files within the "
        "issue's 30 MB, the runs took "
        + "; ".join(
            f"N = {n}: t/N = {', '.join(f'{t / n:g}' for t in steps)} of {count} samples"
            for n, (steps, count) in _snapshot_plan(r).items()
        )
        + ". Every other number of the plan is as planned.",
        "",
        "## Profiles around the band (mean over the snapshot samples)",
        "",
        "| N | t/N | offset | density | age / t |",
        "|---|---|---|---|---|",
    ]
    for (n, t), v in r.items():
        off = v["profiles"][0][0]
        dens = np.mean([p[1] for p in v["profiles"]], axis=0)
        age = np.mean([p[2] for p in v["profiles"]], axis=0) / t
        for k in (0, 1, 2, 3, 5, 10, 20):
            if not np.any(off == k):  # a column shorter than the offset
                continue
            i = int(np.flatnonzero(off == k)[0])
            lines.append(f"| {n} | {t / n:g} | {k} | {dens[i]:.4g} | {age[i]:.3g} |")
    lines += ["", timings_line(results, ("ages_",))]
    return scenes.write_page(docs, "README.md", lines)


def main(argv=None) -> int:
    def make(results, docs):
        return write_page(analyse(load(results)), docs, results)

    return scenes.page_main(__doc__, HERE / "results", ROOT / "docs" / "ages", make, argv)


if __name__ == "__main__":
    sys.exit(main())
