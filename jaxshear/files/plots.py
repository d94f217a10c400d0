"""Figures of a result Dataset: observables against t/N (PRL 84, 3851, Figs. 2-3) and
density snapshots (Fig. 4).

The figures are plain :class:`matplotlib.figure.Figure` objects drawn by the Agg canvas:
they need no display, and neither importing this module nor writing a figure changes
matplotlib's backend or pyplot's list of open figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def panels(ds: xr.Dataset, figure: str) -> list:
    """The observables of the result that the figure ``figure`` draws (their entries'
    :class:`jaxshear.dynamics.observables.Panel`), in canonical order."""
    from jaxshear.dynamics.observables import OBSERVABLES

    return [
        o
        for o in OBSERVABLES.values()
        if o.panel is not None and o.panel.figure == figure and o.name in ds.data_vars
    ]


def panel(ds: xr.Dataset, name: str):
    """(variable to plot, transform of its mean, y label, y scale) for observable name.
    With another law than the paper's uniform one, or the objective "max", a panel with a
    ``relabel`` shows the observable's derived variable (see :mod:`jaxshear.files.io`) as it
    is, under the label ``relabel`` gives it."""
    from jaxshear.dynamics.observables import OBSERVABLES

    p = OBSERVABLES[name].panel
    transform = p.transform or (lambda m, n: m)
    derived = OBSERVABLES[name].derived
    if p.relabel is None or not derived or derived[0].name not in ds.data_vars:
        return name, transform, p.label, p.yscale  # a file without the derived variables
    from jaxshear.files.io import scene_of

    scene = scene_of(ds)
    if scene.refresh.name == "uniform" and scene.objective == "min":
        return derived[0].name, (lambda m, n: m), p.label, p.yscale
    lo, hi = scene.refresh.bounds()
    mean = scene.refresh.mean(scene.arithmetic_mode.bits)
    label = p.relabel(lo, hi, mean, scene.objective)
    return derived[0].name, (lambda m, n: m), label, p.yscale


def partial_note(ds: xr.Dataset) -> str:
    """The note "PARTIAL (size N at step S)" for a partial result (a run in progress or
    stopped), "" for a finished one."""
    if not ds.attrs.get("partial"):
        return ""
    where = []
    if "size_reached" in ds.attrs:
        where.append(f"size {int(ds.attrs['size_reached'])}")
    if "step_reached" in ds.attrs:
        where.append(f"step {int(ds.attrs['step_reached'])}")
    return f"PARTIAL ({' at '.join(where) or 'unfinished'})"


def title(ds: xr.Dataset) -> str:
    """The figure title of a result: its ``title``, after :func:`partial_note`."""
    text = str(ds.attrs.get("title", ""))
    note = partial_note(ds)
    return f"{note}: {text}" if note else text


def plot_observables(ds: xr.Dataset, path: str | Path) -> Path:
    """Log-log panels of the observables against t/N, one curve per size, +- 1 SEM."""
    return _save(observables_figure(ds), path)


def observables_figure(ds: xr.Dataset):
    """The figure of :func:`plot_observables` (a matplotlib Figure, not managed by pyplot)."""
    from jaxshear.files.io import series

    shown = panels(ds, "observables")
    if not shown:
        raise ValueError("the result holds no observable to plot")
    fig = _figure(figsize=(4.6 * len(shown), 3.8))
    axes = fig.subplots(1, len(shown), squeeze=False)
    for ax, obs in zip(axes[0], shown, strict=True):
        var, transform, label, scale = panel(ds, obs.name)
        error = obs.panel.error or (lambda s, n: s)
        sems = []
        for n in ds["size"].values:
            sel = series(ds, n)  # this size's grid points, without the padding
            x = sel["t_over_N"].values
            mean = sel[var].values
            sem = sel[f"{var}_sem"].values
            keep = (x > 0) & np.isfinite(mean)
            y = transform(mean[keep], n)
            err = error(np.where(np.isfinite(sem[keep]), sem[keep], 0), n)
            ax.errorbar(x[keep], y, yerr=err, lw=1, elinewidth=0.6, capsize=0, label=f"N = {n}")
            sems.append(err[err > 0])
        ax.set_xscale("log")
        if scale == "symlog":
            # linear within the typical statistical error, so noise around 0 shows as such
            sem_all = np.concatenate(sems) if sems else np.array([])
            thresh = float(np.median(sem_all)) if sem_all.size else 1e-3
            ax.set_yscale("symlog", linthresh=max(thresh, 1e-5))
            ax.axhline(0, color="grey", lw=0.5)
            label += " (symlog: linear near 0)"
        else:
            ax.set_yscale("log")
        ax.set_xlabel("t / N")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    fig.suptitle(title(ds), fontsize=9)
    fig.tight_layout()
    return fig


def plot_aging(ds: xr.Dataset, path: str | Path) -> Path | None:
    """The two-time panels of the band overlap and the density correlation (None if the
    result has neither)."""
    fig = aging_figure(ds)
    return None if fig is None else _save(fig, path)


def aging_figure(ds: xr.Dataset):
    """The two-time observables, one curve per waiting time, one row per size: q(t_w, t_w
    + tau) against tau / N and against tau / t_w (with band_overlap), C(t_w, t_w + tau)
    against tau / N (with density_correlation); a matplotlib Figure not managed by pyplot,
    or None without either. Points with tau = 0 (q = C = 1) are left out of the log axes."""
    from jaxshear.files.io import series

    shown = []  # (variable, y symbol, x scaled by t_w)
    for o in panels(ds, "aging"):
        shown += [(o.name, o.panel.label, False)]
        if o.panel.against_tw:
            shown += [(o.name, o.panel.label, True)]
    if not shown:
        return None
    sizes = ds["size"].values
    fig = _figure(figsize=(4.6 * len(shown), 3.4 * len(sizes)))
    axes = fig.subplots(len(sizes), len(shown), squeeze=False)
    for row, n in zip(axes, sizes, strict=True):
        sel = series(ds, n)
        t = sel["t"].values
        steps = ds["waiting_time_steps"].sel(size=n).values
        for ax, (name, y, by_tw) in zip(row, shown, strict=True):
            v = sel[name].values  # (point, waiting_time)
            for i, tw in enumerate(steps):
                tau = t - tw
                keep = (tau > 0) & np.isfinite(v[:, i])
                if by_tw and tw == 0:
                    continue
                x = tau[keep] / (tw if by_tw else n)
                ax.plot(x, v[keep, i], lw=1, label=f"t_w = {tw / n:g} N")
            ax.set_xscale("log")
            ax.set_xlabel(r"$(t - t_w) / t_w$" if by_tw else r"$(t - t_w) / N$")
            ax.set_ylabel(rf"${y}(t_w, t)$, N = {n}")
            ax.legend(fontsize=6)
    fig.suptitle(title(ds), fontsize=9)
    fig.tight_layout()
    return fig


def _image(field: np.ndarray, disorder: str) -> np.ndarray:
    """A site image (L, W) of a snapshot: bonds averaged over their steps; on the tilted
    lattice the cells off the lattice take the mean of their neighbours in x."""
    img = np.nanmean(field, axis=-1) if disorder == "bond" else field.copy()
    holes = np.isnan(img)
    if holes.any():
        pad = np.pad(img, ((1, 1), (0, 0)), constant_values=np.nan)
        near = np.stack([pad[:-2], pad[2:]])
        count = np.sum(np.isfinite(near), axis=0)
        total = np.sum(np.where(np.isfinite(near), near, 0.0), axis=0)
        fill = np.divide(total, count, out=np.full(img.shape, np.nan), where=count > 0)
        img[holes] = fill[holes]
    return img


def plot_snapshots(ds: xr.Dataset, path: str | Path) -> Path | None:
    """Greyscale density maps (low density dark) of the first snapshot sample (None if the
    result holds no snapshot)."""
    fig = snapshots_figure(ds)
    return None if fig is None else _save(fig, path)


def snapshots_figure(ds: xr.Dataset):
    """The figure of :func:`plot_snapshots` (a matplotlib Figure, not managed by pyplot, or
    None)."""
    from jaxshear.files.io import scene_of

    names = [v for v in ds.data_vars if v.startswith("snapshots_N")]
    if not names:
        return None
    disorder = scene_of(ds).disorder
    n_cols = max(ds[v].shape[1] for v in names)
    fig = _figure(figsize=(2.6 * n_cols, 2.7 * len(names)))
    axes = fig.subplots(len(names), n_cols, squeeze=False)
    for row, v in zip(axes, names, strict=True):
        da = ds[v].isel({ds[v].dims[0]: 0})
        tdim = da.dims[0]
        n = int(v.removeprefix("snapshots_N"))
        for ax in row:
            ax.set_axis_off()
        for j, t in enumerate(da[tdim].values):
            img = _image(da.isel({tdim: j}).values, disorder)
            ax = row[j]
            im = ax.imshow(
                img.T, cmap="gray", vmin=0, vmax=1, origin="lower", interpolation="nearest"
            )
            ax.set_title(f"N = {n}, t = {t} ({t / n:g} N)", fontsize=8)
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.6, label="density")
    fig.suptitle(title(ds), fontsize=9)
    return fig


def _figure(figsize) -> Figure:
    """A figure on its own Agg canvas (no pyplot, no backend switch)."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=120)
    tmp.replace(path)
    return path
