"""Calibrate the chapter-6 correction factor ``z`` (and the power law) to a measured penetration curve.

Usage::

    python -m analysis.calibrate_z curve.csv --compact runs/my_compact [--out my.z.toml]
    python -m tablet calibrate-z curve.csv my.toml --out runs/my     (compacts the file's tablet first)

The thesis's calibration (section 6.3.1) finds the ``z`` for which the model front reproduces the
measured penetration of a formulation.  The model needs the pore state of the formulation's compact:
its porosity ``eps0`` (inside the tablet), the mean particle radius ``r_p0`` and the capillary radius
``r_c`` of the pores at the top face, taken here exactly as the disintegration driver takes them at
``L = 0`` (pore cells of the connected tablet, ``front_model`` sampling of ``params/liquid.toml``).
The fit uses the part of the curve where the thesis's model keeps the pore state at the compact's
(``L <= initial_porosity_depth``, 0.25 mm; :func:`liquid.penetration.calibrate_z`) and reports how far
the model with that ``z`` follows the rest of the curve.  It also fits ``L = a t^b`` to the whole curve
(the Table 5.6 form) with 95 % intervals.

Prints both fits and writes them, with their provenance, to ``--out`` (default: ``<curve>.z.toml`` beside
the curve), atomically.  Exit 2 with one line naming the file and the problem for a curve or compact it
cannot use.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

import params
from liquid.cells import pore_cells
from liquid.penetration import ZFit, calibrate_z, fit_power_law, read_curve
from liquid.pores import FrontPoreState, PoreSampling
from measures.fragments import fragment_summary
from params import ParameterError
from runfolder.files import write_text
from runfolder.manifest import finished_manifest


def compact_pore_state(folder) -> dict:
    """``eps0`` [-], ``r_c`` [m] (pores at the top, as the driver at ``L = 0``), ``r_p0`` [m] of a finished
    compaction run folder, with its formulation and particle count."""
    folder = Path(folder)
    man = finished_manifest(folder)
    if man is None or man.get("kind") != "compaction":
        raise ParameterError(
            f"{folder}: not a finished compaction run (manifest.json); allowed: a compact.py run folder"
        )
    snap = np.load(folder / "snapshot.npz")
    pos, rad = snap["position_m"], snap["radius_m"]
    in_tab = fragment_summary(len(rad), snap["contact_pair"])["in_largest"]
    cells = pore_cells(pos[in_tab], rad[in_tab])
    inside = np.all((cells.centre >= pos[in_tab].min(axis=0)) & (cells.centre <= pos[in_tab].max(axis=0)), axis=1)
    cells = cells.select(inside)
    z_top = float(pos[in_tab, 2].max() + rad.mean())
    h0 = float((pos[in_tab, 2] + rad[in_tab]).max() - (pos[in_tab, 2] - rad[in_tab]).min())
    rules = PoreSampling.from_params(params.load_liquid().front_model)
    r_c = FrontPoreState(h0, rules).update(cells.centre[:, 2], cells.inscribed_radius, z_top, 0.0)
    res = man["results"]
    eps0 = res.get("porosity_in_cylinder_final", res.get("porosity_voxel_final"))
    if not (math.isfinite(r_c) and eps0 and 0 < eps0 < 1):
        raise ParameterError(f"{folder}: no pore state (r_c = {r_c}, eps0 = {eps0}); allowed: a settled compact")
    return {
        "eps0": float(eps0),
        "r_c": float(r_c),
        "r_p0": float(rad.mean()),
        "formulation": man["parameters"].get("formulation"),
        "particles": int(rad.size),
    }


def calibrate_on_compact(t, depth, state: dict, window_depth: float | None = None):
    """:func:`liquid.penetration.calibrate_z` on a compact's pore state (:func:`compact_pore_state`) with the
    liquid of ``params/liquid.toml``; ``window_depth`` [m] defaults to ``front_model.initial_porosity_depth``."""
    liq = params.load_liquid()
    w = liq.water.values
    return calibrate_z(
        t,
        depth,
        eps0=state["eps0"],
        r_c=state["r_c"],
        r_p0=state["r_p0"],
        surface_tension=w["surface_tension"],
        contact_angle=w["contact_angle"],
        viscosity=w["viscosity"],
        window_depth=liq.front_model.initial_porosity_depth if window_depth is None else window_depth,
    )


def _toml_text(curve, compact, state, zfit: ZFit, plaw) -> str:
    lo, hi = zfit.z_interval
    return "\n".join(
        [
            "# Written by python -m analysis.calibrate_z (section 6.3.1 calibration on the pore state of the compact).",
            "[z]",
            f"value = {zfit.z:.6g}",
            f"interval_95 = [{lo:.6g}, {hi:.6g}]",
            f"window_depth_mm = {1e3 * zfit.window_depth_m:g}",
            f"points_in_window = {zfit.points_in_window}",
            f"rmse_window_um = {1e6 * zfit.rmse_window_m:.4g}",
            f"rmse_whole_um = {1e6 * zfit.rmse_whole_m:.4g}",
            f"rmse_whole_relative = {zfit.rmse_whole_relative:.4g}",
            f'curve = "{curve}"',
            f'compact = "{compact}"',
            f'formulation = "{state["formulation"]}"',
            f"eps0 = {state['eps0']:.6g}",
            f"r_c_um = {1e6 * state['r_c']:.6g}",
            f"r_p0_um = {1e6 * state['r_p0']:.6g}",
            "",
            "[power_law]  # L = a t^b over the whole curve, L in mm, t in s (the form of Table 5.6)",
            f"a = {1e3 * plaw.a:.6g}",
            f"a_interval_95 = [{1e3 * plaw.a_interval[0]:.6g}, {1e3 * plaw.a_interval[1]:.6g}]",
            f"b = {plaw.b:.6g}",
            f"b_interval_95 = [{plaw.b_interval[0]:.6g}, {plaw.b_interval[1]:.6g}]",
            f"rmse_um = {1e6 * plaw.rmse:.4g}",
            f"points = {plaw.points}",
            "",
        ]
    )


def calibrate(curve: Path, compact: Path, out: Path | None = None) -> str:
    """Fit ``z`` and the power law to the penetration ``curve`` (CSV) on the pore state of the finished compaction
    run ``compact``; write both to ``out`` (default ``<curve>.z.toml``) atomically and return the report's text.
    Raises :class:`params.ParameterError` or ``ValueError`` for a curve or compact it cannot use."""
    t, depth = read_curve(curve)
    state = compact_pore_state(compact)
    window = params.load_liquid().front_model.initial_porosity_depth
    zfit = calibrate_on_compact(t, depth, state, window)
    plaw = fit_power_law(t, depth)
    out = out or Path(curve).with_suffix(".z.toml")
    write_text(out, _toml_text(curve, compact, state, zfit, plaw))
    lo, hi = zfit.z_interval
    return (
        f"z = {zfit.z:.4g} (95 % {lo:.4g} - {hi:.4g}) from {zfit.points_in_window} points with L <= "
        f"{1e3 * window:g} mm; model against the window: RMSE {1e6 * zfit.rmse_window_m:.3g} um; against the whole "
        f"curve (to {1e3 * zfit.max_depth_m:.3g} mm): RMSE {1e6 * zfit.rmse_whole_m:.3g} um "
        f"({100 * zfit.rmse_whole_relative:.1f} % of the deepest point)\n"
        f"pore state of {compact}: eps0 = {100 * state['eps0']:.2f} %, r_c = {1e6 * state['r_c']:.3g} um, "
        f"r_p0 = {1e6 * state['r_p0']:.3g} um\n"
        f"power law: L = {1e3 * plaw.a:.4g} mm s^-b t^{plaw.b:.4g} (a {1e3 * plaw.a_interval[0]:.4g} - "
        f"{1e3 * plaw.a_interval[1]:.4g}, b {plaw.b_interval[0]:.4g} - {plaw.b_interval[1]:.4g}), "
        f"RMSE {1e6 * plaw.rmse:.3g} um\nwrote {out}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.calibrate_z", description=__doc__.splitlines()[0])
    ap.add_argument("curve", type=Path, help="CSV with time_s|time_min and depth_m|depth_mm|depth_um columns")
    ap.add_argument("--compact", type=Path, required=True, help="finished compaction run folder of the formulation")
    ap.add_argument("--out", type=Path, default=None, help="TOML to write (default: <curve>.z.toml)")
    args = ap.parse_args(argv)
    try:
        print(calibrate(args.curve, args.compact, args.out))
    except (ParameterError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
