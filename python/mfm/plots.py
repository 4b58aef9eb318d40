"""Figures with matplotlib: a map's components (Fig. 9), the differences of two maps (Fig. 10),
trajectories over a map with their truth or landmarks (Figs. 12-13), error CDFs (Fig. 14). Each returns its Figure and, given `path`, also
writes it (PNG or any format matplotlib knows by the suffix)."""

import matplotlib.pyplot as plt
import numpy as np

from . import error_stats

_COMPONENTS = (("north", 1), ("east", 0), ("vertical (up)", 2))


def _finish(fig, path):
    if path is not None:
        fig.savefig(path, dpi=110, bbox_inches="tight")
    return fig


def _magnitude(map_):
    return np.linalg.norm(map_.field_n_uT, axis=2)


def _panels(n, extent):
    """A figure of n map panels: side by side for a squarish floor, stacked for a wide one."""
    x0, x1, y0, y1 = extent
    aspect = (x1 - x0) / max(y1 - y0, 1e-9)
    if aspect > 2:
        w = 10.0
        fig, axes = plt.subplots(n, 1, figsize=(w, n * (w / aspect + 0.9)), constrained_layout=True, squeeze=False)
    else:
        fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.8), constrained_layout=True, squeeze=False)
    return fig, list(axes.flat)


def _robust_limits(values):
    """The 1st and 99th percentiles of the finite values: a few anomalies do not flatten the rest."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return 0.0, 1.0
    lo, hi = np.percentile(v, [1, 99])
    return float(lo), float(hi if hi > lo else lo + 1e-6)


def map_panels(map_, title=None, path=None):
    """The map's north, east and vertical components and its magnitude [uT], one panel each; with a
    field model's predictive standard deviation (a GP map), a fifth panel of it. Colour scales
    span the 1st to 99th percentile of each panel (the colour bars end in arrows)."""
    f = map_.field_n_uT
    panels = [(name, f[:, :, k]) for name, k in _COMPONENTS] + [("magnitude", _magnitude(map_))]
    sd = map_.field_sd_uT
    if np.isfinite(sd).any():
        panels.append(("predictive sd", sd))
    fig, axes = _panels(len(panels), map_.extent)
    for ax, (name, values) in zip(axes, panels):
        lo, hi = _robust_limits(values)
        im = ax.imshow(values, origin="lower", extent=map_.extent, vmin=lo, vmax=hi,
                       cmap="viridis" if name != "predictive sd" else "magma")
        ax.set_title(f"{name} [uT]")
        ax.set_xlabel("x east [m]")
        ax.set_ylabel("y north [m]")
        ax.set_aspect("equal")
        fig.colorbar(im, ax=ax, shrink=0.9, extend="both")
    if title:
        fig.suptitle(title)
    return _finish(fig, path)


def map_difference(diff, reference_map, title=None, path=None):
    """compare_maps(a, b)'s differences B - A [uT] on the reference map A's grid: north, east,
    vertical and magnitude on zero-centred diverging scales; cells without a common value blank."""
    x0, _, y0, _ = reference_map.extent
    c = reference_map.cell_m
    ix = np.floor((diff["xy_m"][:, 0] - x0) / c).astype(int)
    iy = np.floor((diff["xy_m"][:, 1] - y0) / c).astype(int)
    names = (("north", "north"), ("east", "east"), ("vertical (up)", "up"), ("magnitude", "magnitude"))
    fig, axes = _panels(4, reference_map.extent)
    for ax, (name, key) in zip(axes, names):
        grid = np.full((reference_map.ny, reference_map.nx), np.nan)
        grid[iy, ix] = diff[f"d_{key}_uT"]
        lim = max(abs(v) for v in _robust_limits(grid))
        im = ax.imshow(grid, origin="lower", extent=reference_map.extent, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_title(f"{name}: RMS {diff[key]['rms']:.2f} uT")
        ax.set_xlabel("x east [m]")
        ax.set_ylabel("y north [m]")
        ax.set_aspect("equal")
        fig.colorbar(im, ax=ax, shrink=0.9, extend="both", label="B - A [uT]")
    if title:
        fig.suptitle(title)
    return _finish(fig, path)


def trajectories(map_, results, recording=None, title=None, path=None):
    """Located walks (locate()'s dicts, by label) over the map's magnitude, with the recording's
    truth (simulation) or landmarks (real logs) if given."""
    fig, ax = plt.subplots(figsize=(7, 6), constrained_layout=True)
    if map_ is not None:
        im = ax.imshow(_magnitude(map_), origin="lower", extent=map_.extent, cmap="Greys", alpha=0.6)
        fig.colorbar(im, ax=ax, fraction=0.03, pad=0.02, label="|B| [uT]")
    if recording is not None:
        truth, marks = recording.truth, recording.landmarks
        if len(truth):
            ax.plot(truth[:, 1], truth[:, 2], "k-", lw=1.5, label="truth")
        if len(marks):
            ax.plot(marks[:, 1], marks[:, 2], "ks", mfc="none", ms=6, label="landmarks")
    for label, res in results.items():
        xy = res["xy_m"]
        ax.plot(xy[:, 0], xy[:, 1], lw=1.2, label=label)
        ax.plot(xy[0, 0], xy[0, 1], "o", color=ax.lines[-1].get_color())
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    return _finish(fig, path)


def error_cdf(errors, title=None, path=None):
    """Empirical CDFs of horizontal errors [m] (arrays, by label), with each one's RMS in its label."""
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for label, e in errors.items():
        e = np.sort(np.asarray(e, dtype=float))
        if e.size == 0:
            continue
        rms = error_stats(e)["rms"]
        ax.step(e, np.arange(1, e.size + 1) / e.size, where="post", label=f"{label} (RMS {rms:.2f} m)")
    ax.set_xlabel("horizontal error [m]")
    ax.set_ylabel("fraction of epochs")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    return _finish(fig, path)
