"""The thesis's figures for simulated runs, one function per figure, each writing a PNG and returning its path.

Time-series figures take ``{label: table}`` so several runs share one plot
(the comparison report); the tables are a run's ``timeseries.csv`` (columns of
``docs/run_format.md``) or the :mod:`analysis.run_analysis` tables.  Axes carry
units; data are SI and scaled for display only (mm, um, kPa, MPa).

=============================== ============================================================
function                        thesis figure
=============================== ============================================================
:func:`compaction_curve`        Fig. 5.5/5.6 (compression profile)
:func:`normalised_swelling`     Fig. 5.7 / 6.9 (normalised swelling vs T*)
:func:`swelling_panels`         Fig. 5.7 / 6.9, one panel per formulation series (any measure)
:func:`porosity_and_force`      Fig. 5.8 (porosity of tablet and wetted volume; force)
:func:`pore_size_distributions` Fig. 5.9 (PSDs at 0, half and maximum swelling time)
:func:`porosity_maps`           Fig. 5.10/5.11 (cumulative porosity maps of the cuboid)
:func:`porosity_profiles`       porosity along z of the cuboid (front marked)
:func:`mean_pore_size`          Fig. 5.12a (mean pore size of the wetted cells)
:func:`ps_ratio_vs_depth`       Fig. 5.12b (PS/PS0 up to 0.2 mm behind the front vs L)
:func:`ps_ratio_vs_height`      Fig. 5.13 (PS/PS0 of pores < 30 um vs height, front marked)
:func:`front_depth`             Fig. 6.6 (L vs t with the experimental power law)
:func:`capillary_pressure`      Fig. 6.7 (Pc vs L)
:func:`permeability`            Fig. 6.8 (K vs t)
:func:`released_fraction`       released fraction over time
:func:`fragment_sizes`          fragment-size distribution over time
=============================== ============================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from measures.curves import normalised_swelling as _normalise
from runfolder.files import save_figure

MM, UM = 1e3, 1e6
KEY_NAMES = {"t0": "initial", "half": "half-way to max. swelling", "max": "max. swelling"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, out) -> Path:
    path = save_figure(fig, out)
    _plt().close(fig)
    return path


def _col(df, name):
    return df[name].to_numpy(float) if name in df else np.full(len(df), np.nan)


def _has(series: dict, column) -> bool:
    return any(column in df and np.isfinite(df[column].to_numpy(float)).any() for df in series.values())


def compaction_curve(compaction: dict, out) -> Path:
    """Compression profile: punch pressure over time and porosity against pressure (Fig. 5.5/5.6).

    Parameters
    ----------
    compaction : dict
        ``{label: compaction.csv table}``.
    out : path-like
        PNG to write.
    """
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for label, df in compaction.items():
        t = _col(df, "time_s") * 1e3
        p = _col(df, "pressure_reported_Pa") / 1e6
        a.plot(t, p, label=label)
        b.plot(p, _col(df, "porosity_voxel"), label=label)
    a.set(xlabel="t [ms]", ylabel="compaction pressure [MPa]", title="(a) pressure")
    b.set(xlabel="compaction pressure [MPa]", ylabel="voxel porosity [-]", title="(b) porosity")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _finish(fig, out)


def normalised_swelling(series: dict, out) -> Path:
    """Swelling divided by its maximum against ``T* = t D / H0^2`` (Fig. 5.7 / 6.9), several runs on one plot."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, df in series.items():
        s = _col(df, "swelling_m")
        if not np.nanmax(s, initial=0) > 0:
            continue
        ax.plot(_col(df, "t_star"), _normalise(s), label=label)
    ax.set(
        xlabel="T* = t D / H$_0^2$ [-]", ylabel="normalised swelling [-]", title="Normalised swelling (Fig. 5.7 / 6.9)"
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, out)


def swelling_panels(
    panels: dict, out, column: str = "swelling_m", dashed=(), marks: dict | None = None, colours: dict | None = None
) -> Path:
    """Swelling divided by its maximum against ``T*``, one panel per group of runs (Fig. 5.7 / 6.9 for a
    porosity or a disintegrant series side by side).

    Parameters
    ----------
    panels : dict
        ``{panel title: {label: table}}``; a table has ``t_star`` and ``column``.
    out : path-like
        PNG to write.
    column : str
        The swelling measure [m]: ``swelling_m`` (front face), ``holder_signal_m``, ``thickness_swelling_m``.
    dashed : collection of str
        Labels drawn dashed (e.g. the thesis-scale runs).
    marks : dict, optional
        ``{panel title: {label: T*_max}}`` marked with a dot on its curve at 1.
    colours : dict, optional
        ``{label: colour}``, so that one formulation keeps its colour across panels (default: the colour cycle in
        each panel's order).
    """
    plt = _plt()
    n = max(len(panels), 1)
    cols = min(n, 2)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.5 * cols, 3.8 * rows), squeeze=False)
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (title, series) in zip(axes.flat, panels.items()):
        for k, (label, df) in enumerate(series.items()):
            s = _col(df, column)
            if not np.nanmax(s, initial=0) > 0:
                continue
            c = (colours or {}).get(label, cycle[k % len(cycle)])
            ax.plot(
                _col(df, "t_star"),
                _normalise(np.nan_to_num(s)),
                color=c,
                ls="--" if label in dashed else "-",
                label=label,
            )
            mark = (marks or {}).get(title, {}).get(label, np.nan)
            if np.isfinite(mark):
                ax.plot([mark], [1.0], "o", color=c, ms=4)
        ax.set(xlabel="T* = t D / H$_0^2$ [-]", ylabel="normalised swelling [-]", title=title)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no swelling run", ha="center", va="center", transform=ax.transAxes)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    return _finish(fig, out)


def porosity_and_force(series: dict, out, cuboid: dict | None = None) -> Path:
    """Porosity of the tablet and of the wetted volume, and interparticle force, over time (Fig. 5.8).

    Parameters
    ----------
    series : dict
        ``{label: timeseries}`` (``porosity_voxel_tablet``, ``porosity_voxel_wetted``, ``eps_wetted_cells``,
        ``force_mean_N``, ``force_max_N``).
    out : path-like
    cuboid : dict, optional
        ``{label: cuboid_porosity table}`` (snapshot voxel porosity of the central cuboid and its wetted part).
    """
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, df) in enumerate(series.items()):
        c = colours[k % len(colours)]
        t = _col(df, "time_s")
        a.plot(t, _col(df, "porosity_voxel_tablet"), color=c, label=f"{label}: tablet")
        a.plot(t, _col(df, "porosity_voxel_wetted"), color=c, ls="--", label=f"{label}: wetted volume")
        if _has({label: df}, "eps_wetted_cells"):
            a.plot(t, _col(df, "eps_wetted_cells"), color=c, ls=":", label=f"{label}: wetted cells")
        if cuboid and label in cuboid and cuboid[label] is not None and len(cuboid[label]):
            cb = cuboid[label]
            a.plot(cb["time_s"], cb["porosity_cuboid"], "o", color=c, ms=4, label=f"{label}: central cuboid")
            a.plot(
                cb["time_s"],
                cb["porosity_cuboid_wetted"],
                "^",
                color=c,
                ms=4,
                mfc="none",
                label=f"{label}: cuboid, wetted part",
            )
        b.plot(t, _col(df, "force_mean_N"), color=c, label=f"{label}: mean")
        if _has({label: df}, "force_max_N"):
            b.plot(t, _col(df, "force_max_N"), color=c, ls="--", label=f"{label}: max")
    a.set(xlabel="t [s]", ylabel="porosity [-]", title="(a) porosity")
    b.set(xlabel="t [s]", ylabel="interparticle force [N]", title="(b) force on the particles")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _finish(fig, out)


def pore_size_distributions(psd: dict, out) -> Path:
    """PSDs of the triangulation cells at t = 0, half-way and at maximum swelling, by number and by volume (Fig. 5.9).

    Parameters
    ----------
    psd : dict
        ``{label: psd table}`` (:func:`analysis.run_analysis.psd_table`), one row of panels per run.
    """
    plt = _plt()
    n = max(len(psd), 1)
    fig, axes = plt.subplots(n, 2, figsize=(10, 3.6 * n), squeeze=False)
    for row, (label, df) in enumerate(psd.items()):
        for col, (w, name) in enumerate((("fraction_number", "by number"), ("fraction_volume", "by pore volume"))):
            ax = axes[row, col]
            for key, g in df.groupby("label", sort=False):
                ax.step(
                    g["r_mid_m"] * UM,
                    g[w],
                    where="mid",
                    label=f"{KEY_NAMES.get(key, key)} ({g['time_s'].iloc[0]:.2f} s)",
                )
            ax.set(
                xlabel="pore radius (inscribed) [um]",
                ylabel="fraction of pores [-]" if col == 0 else "fraction of pore volume [-]",
                title=f"{label}: {name}",
            )
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    return _finish(fig, out)


def porosity_maps(maps: dict, out, times: dict | None = None) -> Path:
    """Cumulative porosity maps of the central cuboid along x, y and z at the key times (Fig. 5.10/5.11).

    Parameters
    ----------
    maps : dict
        ``{label: {"x"|"y"|"z": (map, extent)}}`` (:func:`analysis.run_analysis.voxel_tables`).
    times : dict, optional
        ``{label: time_s}`` for the row titles.
    """
    plt = _plt()
    labels = list(maps)
    fig, axes = plt.subplots(len(labels), 3, figsize=(12, 3.8 * len(labels)), squeeze=False)
    vals = np.concatenate([m[ax][0].ravel() for m in maps.values() for ax in m])
    vmin, vmax = float(np.min(vals)), float(np.max(vals))
    names = {"x": ("y [mm]", "z [mm]"), "y": ("x [mm]", "z [mm]"), "z": ("x [mm]", "y [mm]")}
    im = None
    for r, lab in enumerate(labels):
        for c, ax_name in enumerate(("x", "y", "z")):
            arr, ext = maps[lab][ax_name]
            ax = axes[r, c]
            im = ax.imshow(
                arr.T,
                origin="lower",
                extent=tuple(np.asarray(ext) * MM),
                vmin=vmin,
                vmax=vmax,
                cmap="viridis",
                aspect="equal",
                interpolation="nearest",
            )
            t = f", t = {times[lab]:.2f} s" if times and lab in times else ""
            ax.set(xlabel=names[ax_name][0], ylabel=names[ax_name][1])
            ax.set_title(f"{KEY_NAMES.get(lab, lab)}{t}\nsummed along {ax_name}", fontsize=9)
    fig.subplots_adjust(hspace=0.45, wspace=0.35, right=0.86)
    fig.colorbar(im, cax=fig.add_axes((0.89, 0.25, 0.02, 0.5)), label="void fraction (cumulative porosity) [-]")
    return _finish(fig, out)


def porosity_profiles(profiles: pd.DataFrame, out, snapshots=None) -> Path:
    """Porosity of each z slice of the central cuboid at chosen snapshots, the front marked.

    Parameters
    ----------
    profiles : DataFrame
        ``snapshot, time_s, z_front_m, z_m, porosity`` (:func:`analysis.run_analysis.voxel_tables`).
    snapshots : sequence of int, optional
        Snapshots to draw (default: all, at most 6 evenly chosen).
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ids = sorted(profiles["snapshot"].unique())
    if snapshots is None:
        snapshots = [ids[i] for i in np.unique(np.linspace(0, len(ids) - 1, min(6, len(ids))).round().astype(int))]
    cmap = plt.get_cmap("viridis")
    z_lo, z_hi = profiles["z_m"].min() * MM, profiles["z_m"].max() * MM
    for k, s in enumerate(snapshots):
        g = profiles[profiles["snapshot"] == s]
        col = cmap(k / max(len(snapshots) - 1, 1))
        ax.plot(g["porosity"], g["z_m"] * MM, color=col, label=f"t = {g['time_s'].iloc[0]:.2f} s")
        z_front = g["z_front_m"].iloc[0] * MM
        if z_lo <= z_front <= z_hi:  # a front through the tablet is not drawn below it (the axis stays the tablet's)
            ax.axhline(z_front, color=col, ls=":", lw=1)
    if z_hi > z_lo:
        ax.set_ylim(z_lo, z_hi)
    ax.set(
        xlabel="porosity of the slice [-]",
        ylabel="height z [mm]",
        title="Porosity along z, central cuboid (dotted: front)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _finish(fig, out)


def mean_pore_size(depth: dict, out) -> Path:
    """Mean inscribed radius of the wetted cells (and of those ahead of the front) over time (Fig. 5.12a)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, df) in enumerate(depth.items()):
        c = colours[k % len(colours)]
        ax.plot(
            df["time_s"],
            _col(df, "mean_radius_wetted_m") * UM,
            "o-",
            color=c,
            ms=3,
            label=f"{label}: wetted (behind front)",
        )
        ax.plot(
            df["time_s"],
            _col(df, "mean_radius_ahead_m") * UM,
            "s--",
            color=c,
            ms=3,
            mfc="none",
            label=f"{label}: dry (ahead)",
        )
    ax.set(xlabel="t [s]", ylabel="mean pore radius [um]", title="Mean pore size (Fig. 5.12a)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _finish(fig, out)


def ps_ratio_vs_depth(depth: dict, out, window=2e-4) -> Path:
    """PS/PS0 of the pores up to ``window`` behind the front against the penetration depth L (Fig. 5.12b)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, df in depth.items():
        ok = np.isfinite(_col(df, "ps_ratio"))
        ax.plot(_col(df, "front_depth_m")[ok] * MM, _col(df, "ps_ratio")[ok], "o-", ms=3, label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set(
        xlabel="liquid penetration depth L [mm]",
        ylabel="PS/PS$_0$ [-]",
        title=f"Pores up to {window * MM:.1f} mm behind the front (Fig. 5.12b)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, out)


def ps_ratio_vs_height(pores: pd.DataFrame, slabs: pd.DataFrame, out, small_pore=30e-6) -> Path:
    """PS/PS0 of the matched pores below ``small_pore`` against height, one panel per time,
    front as a black line (Fig. 5.13)."""
    plt = _plt()
    times = sorted(pores["time_s"].unique()) if len(pores) else []
    fig, axes = plt.subplots(1, max(len(times), 1), figsize=(5.5 * max(len(times), 1), 4), squeeze=False)
    for ax, t in zip(axes[0], times):
        p = pores[pores["time_s"] == t]
        ax.scatter(p["z_m"] * MM, p["ratio"], s=3, alpha=0.3, label="single pores")
        if len(slabs):
            s = slabs[slabs["time_s"] == t]
            ax.plot(s["z_mid_m"] * MM, s["ps_ratio"], "r-", lw=1.5, label="slab mean")
        z_lo, z_hi = p["z_m"].min() * MM, p["z_m"].max() * MM
        z_front = p["z_front_m"].iloc[0] * MM
        if z_lo <= z_front <= z_hi:  # the front once through the tablet is left off (the axis stays the tablet's)
            ax.axvline(z_front, color="k", lw=1.5, label="liquid front")
        if z_hi > z_lo:
            ax.set_xlim(z_lo, z_hi)
        ax.axhline(1.0, color="grey", lw=0.8, ls=":")
        ax.set(xlabel="height z [mm]", ylabel="PS/PS$_0$ [-]", title=f"pores < {small_pore * UM:.0f} um, t = {t:.2f} s")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")  # a fixed place: "best" is slow over thousands of points
    return _finish(fig, out)


def front_depth(series: dict, out, power_laws: dict | None = None) -> Path:
    """Liquid penetration depth against time with the experimental power law ``L = a t^b`` (Fig. 6.6).

    Parameters
    ----------
    series : dict
        ``{label: timeseries}`` (``front_depth_m``).
    power_laws : dict, optional
        ``{label: liquid.PowerLaw}`` (Table 5.6), drawn dashed over the run's time span.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, df) in enumerate(series.items()):
        c = colours[k % len(colours)]
        t = _col(df, "time_s")
        ax.plot(t, _col(df, "front_depth_m") * MM, color=c, label=f"{label}: simulated")
        law = (power_laws or {}).get(label)
        if law is not None:
            tt = np.linspace(0.0, np.nanmax(t), 200)
            ax.plot(
                tt,
                law.depth(tt) * MM,
                color=c,
                ls="--",
                label=f"{label}: experimental L = {law.a * MM:.4g} t^{law.b:.3g}",
            )
    ax.set(xlabel="t [s]", ylabel="liquid penetration depth L [mm]", title="Liquid front (Fig. 6.6)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _finish(fig, out)


def capillary_pressure(series: dict, out) -> Path:
    """Capillary pressure against penetration depth (Fig. 6.7)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, df in series.items():
        ax.plot(_col(df, "front_depth_m") * MM, _col(df, "capillary_pressure_Pa") / 1e3, label=label)
    ax.set(
        xlabel="liquid penetration depth L [mm]",
        ylabel="capillary pressure P$_c$ [kPa]",
        title="Capillary pressure (Fig. 6.7)",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, out)


def permeability(series: dict, out) -> Path:
    """Permeability of the wetted volume against time, log scale (Fig. 6.8)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, df in series.items():
        k = _col(df, "permeability_m2")
        ok = np.isfinite(k) & (k > 0)
        ax.plot(_col(df, "time_s")[ok], k[ok], label=label)
    if ax.lines:
        ax.set_yscale("log")
    ax.set(xlabel="t [s]", ylabel="permeability K [m$^2$]", title="Permeability (Fig. 6.8)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _finish(fig, out)


def released_fraction(series: dict, out) -> Path:
    """Fraction of particles released (no contact) over time, overall and per material (dotted)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, df) in enumerate(series.items()):
        c = colours[k % len(colours)]
        t = _col(df, "time_s")
        ax.plot(t, _col(df, "released_fraction"), color=c, label=f"{label}: all")
        for col in [c_ for c_ in df.columns if c_.startswith("released_fraction_")]:
            ax.plot(t, _col(df, col), color=c, ls=":", lw=1, label=f"{label}: {col.removeprefix('released_fraction_')}")
    ax.axhline(0.5, color="grey", lw=0.8, ls="--")
    ax.set(xlabel="t [s]", ylabel="released fraction [-]", title="Particles released from the tablet")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _finish(fig, out)


def break_up(ts: pd.DataFrame, carried: pd.DataFrame, out) -> Path:
    """Break-up over time: the largest fragment's and the carried-away share of the dry mass (lines), and every
    fragment carried away as a dot at the time it went, by its share of the mass (right axis)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    t = _col(ts, "time_s")
    ax.plot(t, _col(ts, "largest_fragment_mass_fraction"), label="largest fragment")
    ax.plot(t, _col(ts, "carried_away_fraction"), label="carried away")
    ax.axhline(0.1, color="grey", lw=0.8, ls="--", label="disintegrated below")
    ax.set(xlabel="t [s]", ylabel="share of the dry mass [-]", title="Break-up of the tablet", ylim=(0, 1.02))
    ax.grid(alpha=0.3)
    if len(carried):
        ax2 = ax.twinx()
        ax2.scatter(carried["time_s"], carried["mass_fraction"], s=8, color="k", alpha=0.5, label="fragments")
        ax2.set_yscale("log")
        ax2.set_ylabel("fragment carried away: share of the mass [-]")
    ax.legend(fontsize=7, loc="center left")
    return _finish(fig, out)


def fragment_sizes(frag: pd.DataFrame, out) -> Path:
    """Fragment-size distribution per snapshot: number of fragments of at least a given size, coloured by time."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    cmap = plt.get_cmap("viridis")
    tmax = float(frag["time_s"].max()) if len(frag) else 1.0
    for _, g in frag.groupby("snapshot"):
        sizes = np.sort(g["size"].to_numpy())[::-1]
        ax.step(
            sizes, np.arange(1, len(sizes) + 1), where="post", color=cmap(float(g["time_s"].iloc[0]) / (tmax or 1.0))
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, tmax))
    fig.colorbar(sm, ax=ax, label="t [s]")
    ax.set(
        xlabel="fragment size [particles]",
        ylabel="fragments at least this size [-]",
        title="Fragment sizes (contact graph)",
    )
    ax.grid(alpha=0.3, which="both")
    return _finish(fig, out)
