"""The colour maps of Figure 6.10 over (c_CCS, eps0): (a) T*_max, (b) minimum PS/PS0 behind the front.

The thesis built its maps from the simulated points and "predicted" the rest of the
plane by interpolation.  Here the values of the completed points (replicates averaged)
are interpolated on a 101 x 101 grid with :func:`scipy.interpolate.griddata`: piecewise
cubic (Clough-Tocher, C1-smooth) on the Delaunay triangulation of the points when there
are at least four of them not on a line, otherwise linear.  Nothing is extrapolated:
outside the convex hull of the completed points the map is blank, so a failed corner
point shows as a hole instead of an invented value.  The data points are drawn with
their values; failed points as crosses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from runfolder.files import save_figure, write_csv

PANELS = (("t_star_max", "(a) $T^*_{max}$ [-]", "viridis"), ("min_ps_over_ps0", "(b) minimum PS/PS$_0$ [-]", "magma"))


def interpolate(x, y, v, xi, yi, method: str = "auto"):
    """Interpolate scattered ``v(x, y)`` onto the grid ``xi`` x ``yi``.

    Parameters
    ----------
    x, y, v : array_like
        Point coordinates (e.g. c_CCS [%], eps0 [%]) and values; NaN values are dropped.
    xi, yi : array_like
        Grid axes.
    method : {"auto", "cubic", "linear", "nearest"}
        ``auto``: cubic with >= 4 non-collinear points, else linear (nearest for < 3 points).

    Returns
    -------
    ndarray, shape (len(yi), len(xi))
        NaN outside the convex hull (except ``nearest``).
    """
    from scipy.interpolate import griddata

    x, y, v = (np.asarray(a, float) for a in (x, y, v))
    ok = np.isfinite(v) & np.isfinite(x) & np.isfinite(y)
    x, y, v = x[ok], y[ok], v[ok]
    X, Y = np.meshgrid(xi, yi)
    if v.size == 0:
        return np.full(X.shape, np.nan)
    # scale both axes to [0, 1] so the triangulation does not depend on the units
    sx = np.ptp(xi) or 1.0
    sy = np.ptp(yi) or 1.0
    pts = np.column_stack([(x - np.min(xi)) / sx, (y - np.min(yi)) / sy])
    grid = ((X - np.min(xi)) / sx, (Y - np.min(yi)) / sy)
    collinear = v.size < 3 or np.linalg.matrix_rank(np.column_stack([pts, np.ones(len(pts))])) < 3
    if method == "auto":
        method = "nearest" if v.size < 3 or collinear else ("cubic" if v.size >= 4 else "linear")
    if method in ("cubic", "linear") and collinear:
        method = "nearest"
    return griddata(pts, v, grid, method=method)


def _mean_by_levels(df, value):
    g = df.groupby(["c_ccs_pct", "eps0_target_pct"], as_index=False)[value].mean()
    return g.c_ccs_pct.to_numpy(), g.eps0_target_pct.to_numpy(), g[value].to_numpy(float)


def figure_6_10(results, path, title: str = "", method: str = "auto", n: int = 101, xlabel: str = "$c_{CCS}$ [%w/w]"):
    """Draw the two maps of Figure 6.10 from a results table; write the PNG and the gridded values.

    Parameters
    ----------
    results : pandas.DataFrame or path
        ``results.csv`` of a sweep (:mod:`doe.collect`).
    path : path
        PNG to write; the interpolated grids go beside it as ``<stem>_grid.csv``
        (``c_ccs_pct, eps0_pct, t_star_max, min_ps_over_ps0``).
    title : str
        Figure title.
    method : str
        See :func:`interpolate`.
    n : int
        Grid points per axis.

    Returns
    -------
    Path
        The PNG.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    df = pd.read_csv(results) if not isinstance(results, pd.DataFrame) else results
    done = df[df.status == "done"]
    failed = df[df.status == "failed"]
    xi = (
        np.linspace(df.c_ccs_pct.min(), df.c_ccs_pct.max(), n)
        if df.c_ccs_pct.nunique() > 1
        else np.array([df.c_ccs_pct.min() - 0.5, df.c_ccs_pct.min() + 0.5])
    )
    yi = (
        np.linspace(df.eps0_target_pct.min(), df.eps0_target_pct.max(), n)
        if df.eps0_target_pct.nunique() > 1
        else np.array([df.eps0_target_pct.min() - 0.5, df.eps0_target_pct.min() + 0.5])
    )
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), layout="constrained")
    grids = {}
    for ax, (col, label, cmap) in zip(axes, PANELS):
        vals = done[col] if col in done else pd.Series(dtype=float)
        if len(done) and np.isfinite(vals.to_numpy(float)).any():
            x, y, v = _mean_by_levels(done, col)
            Z = interpolate(x, y, v, xi, yi, method)
            grids[col] = Z
            if np.isfinite(Z).any():
                lo, hi = float(np.nanmin(Z)), float(np.nanmax(Z))
                flat = hi - lo <= 1e-9 * max(abs(lo), abs(hi), 1e-30)
                if flat:  # one value everywhere: round-off must not draw a pattern
                    Z = np.where(np.isfinite(Z), 0.5 * (lo + hi), np.nan)
                    lo, hi = lo - 0.05 * abs(lo) - 1e-12, hi + 0.05 * abs(hi) + 1e-12
                m = ax.pcolormesh(xi, yi, Z, shading="auto", cmap=cmap, vmin=lo, vmax=hi)
                fig.colorbar(m, ax=ax, label=label.split(" ", 1)[1])
                if not flat and np.isfinite(Z).sum() > 3:
                    cs = ax.contour(xi, yi, Z, levels=6, colors="w", linewidths=0.6)
                    ax.clabel(cs, fontsize=7, fmt="%.3g")
            ok = np.isfinite(v)
            ax.scatter(x[ok], y[ok], c="k", s=18, zorder=3)
            xmid = 0.5 * (xi[0] + xi[-1])
            for xx, yy, vv in zip(x[ok], y[ok], v[ok]):
                right = xx > xmid  # label towards the inside of the map
                ax.annotate(
                    f"{vv:.3g}",
                    (xx, yy),
                    textcoords="offset points",
                    xytext=(-5 if right else 5, 5),
                    ha="right" if right else "left",
                    fontsize=8,
                    bbox=dict(boxstyle="round,pad=0.15", fc="w", ec="none", alpha=0.7),
                    annotation_clip=False,
                )
            if (~ok).any():
                ax.scatter(x[~ok], y[~ok], facecolors="none", edgecolors="k", s=30, zorder=3, label="no value")
        else:
            grids[col] = np.full((len(yi), len(xi)), np.nan)
            ax.text(0.5, 0.5, "no completed point has this value", ha="center", va="center", transform=ax.transAxes)
        if len(failed):
            ax.scatter(failed.c_ccs_pct, failed.eps0_target_pct, marker="x", c="r", s=60, zorder=4, clip_on=False)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(r"$\epsilon_0$ [%]")
        ax.set_title(label)
        px, py = 0.08 * (xi[-1] - xi[0]), 0.08 * (yi[-1] - yi[0])
        ax.set_xlim(xi[0] - px, xi[-1] + px)
        ax.set_ylim(yi[0] - py, yi[-1] + py)
    if len(failed):
        title = (title + "; " if title else "") + "red x: failed point"
    if title:
        fig.suptitle(title)
    path = Path(path)
    save_figure(fig, path)
    plt.close(fig)
    X, Y = np.meshgrid(xi, yi)
    write_csv(
        path.with_name(path.stem + "_grid.csv"),
        pd.DataFrame({"c_ccs_pct": X.ravel(), "eps0_pct": Y.ravel(), **{k: g.ravel() for k, g in grids.items()}}),
    )
    return path


def maps_for_sweep(out, results=None, method: str = "auto") -> list[Path]:
    """Figure 6.10 for a sweep folder: ``fig_6_10.png`` (one per scheme, ``fig_6_10_<scheme>.png``,
    if scheme is a factor)."""
    import pandas as pd

    out = Path(out)
    df = pd.read_csv(results or out / "results.csv")
    if "disintegrant" in df:  # the general factors: one pair of maps per disintegrant, over its share
        return [
            figure_6_10(
                df[df.disintegrant == d].assign(c_ccs_pct=df.disintegrant_pct),
                out / f"fig_6_10_{d}.png",
                title=f"vDoE {out.name} ({d})",
                method=method,
                xlabel=f"$c_{{{d}}}$ [%w/w]",
            )
            for d in df.disintegrant.dropna().unique()
        ]
    schemes = [s for s in df.scheme.dropna().unique() if str(s)] if "scheme" in df else []
    if len(schemes) <= 1:
        label = f" ({schemes[0]})" if schemes else ""
        return [figure_6_10(df, out / "fig_6_10.png", title=f"vDoE {out.name}{label}", method=method)]
    return [
        figure_6_10(df[df.scheme == s], out / f"fig_6_10_{s}.png", title=f"vDoE {out.name} ({s})", method=method)
        for s in schemes
    ]
