"""Pure-Python showcase (``make demo``): single-particle swelling and liquid fronts.

1. Swelling ``delta r(t)`` of a median particle (``r0 = D50/2``) of each of the
   eight materials of Tables 4.1/4.2, solved exactly (Eq. 4.4), grouped as in
   Figure 4.6, with the closed-form swelling capacity next to Table 4.2's.
2. Liquid front in PH101 tablets at 10, 15 and 22 % porosity: the chapter-6
   model (Eq. 6.1-6.3) with constant pore radius and porosity, next to the
   experimental power laws of Table 5.6.  Two constant pore radii are shown:
   the Kozeny hydraulic radius ``r_h = eps d50 / (6 (1 - eps))`` of the
   packing, and the radius that best reproduces the power law with Table 6.4's
   ``z`` (closed-form least squares), i.e. the effective ``r_c`` the DEM
   triangulation would have to deliver.

Run: ``python -m campaigns.model_showcase --out runs/demo/models`` (what ``make demo`` does).  Writes CSVs (units in the
column names), PNGs and ``manifest.json``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import liquid
import params
import swelling
from runfolder.files import save_figure, write_csv, write_json
from runfolder.manifest import manifest

GROUPS = {
    "(a) PH101, PH102": ["PH101", "PH102"],
    "(b) MCC500, MCC700, MCC1000": ["MCC500", "MCC700", "MCC1000"],
    "(c) L-HPC, CCS, SSG": ["L-HPC", "CCS", "SSG"],
}
PH101_TABLETS = ["PH101_e10", "PH101_e15", "PH101_e22"]


def swelling_curves(materials, n=300, fraction=0.99):
    """Exact ``delta r(t)`` of a median particle of each material.

    Each curve spans ``[0, t_f]`` with ``t_f`` the time to reach ``fraction``
    of the closed-form swelling capacity.

    Returns
    -------
    curves : DataFrame
        Long format: ``material, t_s, r_um, delta_r_um``.
    summary : DataFrame
        Per material: ``r0_um``, closed-form ``delta_r_max_um``, Table 4.2's
        ``delta_r_max_table_um``, ``t50_s``, ``t95_s``.
    """
    rho_w = params.water_density()
    rows, summary = [], []
    for name, m in materials.items():
        r0 = m.r50
        curve = swelling.curve_for(m.q_max, m.true_density, rho_w)
        x_max = curve.x_max
        scale = r0**2 / m.diffusivity  # physical time per unit tau [s]
        t_of = lambda frac: float(curve.tau_of_x(1.0 + frac * (x_max - 1.0)) * scale)  # noqa: E731
        t = np.linspace(0.0, t_of(fraction), n)
        r = swelling.radius(t, r0, m.diffusivity, m.q_max, m.true_density, rho_w)
        rows.append(pd.DataFrame({"material": name, "t_s": t, "r_um": r * 1e6, "delta_r_um": (r - r0) * 1e6}))
        summary.append(
            {
                "material": name,
                "r0_um": r0 * 1e6,
                "q_max": m.q_max,
                "D_um2_s": m.diffusivity * 1e12,
                "delta_r_max_um": (swelling.max_radius(r0, m.q_max, m.true_density, rho_w) - r0) * 1e6,
                "delta_r_max_table_um": m.delta_r_max * 1e6,
                "t50_s": t_of(0.5),
                "t95_s": t_of(0.95),
            }
        )
    return pd.concat(rows, ignore_index=True), pd.DataFrame(summary)


def hydraulic_radius(porosity, d50):
    """Kozeny hydraulic radius of a packing of spheres ``eps d / (6 (1 - eps))`` [m]."""
    return porosity * d50 / (6.0 * (1.0 - porosity))


def liquid_fronts(t_end=60.0, n=241):
    """Chapter-6 front with constant ``r_c`` and ``eps`` vs Table 5.6 for PH101 tablets.

    Returns
    -------
    fronts : DataFrame
        ``formulation, t_s, L_power_law_mm, L_model_rh_mm, L_model_fit_mm``.
    summary : DataFrame
        Per formulation: porosity, ``z``, ``r_h_um``, fitted ``r_c_fit_um``, and
        ``L`` at 10 s of the three curves.
    """
    lp = params.load_liquid()
    water = lp.water
    ph101 = params.load_material("PH101")
    t = np.linspace(0.0, t_end, n)
    rows, summary = [], []
    for name in PH101_TABLETS:
        form = params.load_formulation(name)
        eps0 = form.porosity
        z = lp.z_calibrated[name].z
        law = liquid.PowerLaw(lp.power_law[name].a, lp.power_law[name].b)
        front = liquid.FrontIntegrator(eps0, ph101.r50, z, water.surface_tension, water.contact_angle, water.viscosity)
        r_h = hydraulic_radius(eps0, ph101.d50)
        l_exp = law.depth(t)
        # incremental integrator, constant pore state: identical to the closed form (tested)
        l_rh = np.array([0.0] + [front.step(dt, r_h, eps0) for dt in np.diff(t)])
        # L is proportional to r_c^-1/2: the least-squares radius is closed form
        g = front.closed_form(t, 1.0, eps0)  # L for r_c = 1 m
        s = float(np.dot(l_exp, g) / np.dot(g, g))
        r_fit = s**-2
        l_fit = front.closed_form(t, r_fit, eps0)
        rows.append(
            pd.DataFrame(
                {
                    "formulation": name,
                    "t_s": t,
                    "L_power_law_mm": l_exp * 1e3,
                    "L_model_rh_mm": l_rh * 1e3,
                    "L_model_fit_mm": l_fit * 1e3,
                }
            )
        )
        i10 = int(np.argmin(np.abs(t - 10.0)))
        summary.append(
            {
                "formulation": name,
                "porosity_pct": eps0 * 100,
                "z": z,
                "r_h_um": r_h * 1e6,
                "r_c_fit_um": r_fit * 1e6,
                "L10_power_law_mm": l_exp[i10] * 1e3,
                "L10_model_rh_mm": l_rh[i10] * 1e3,
                "L10_model_fit_mm": l_fit[i10] * 1e3,
            }
        )
    return pd.concat(rows, ignore_index=True), pd.DataFrame(summary)


def plot_swelling(curves, summary, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for ax, (title, names) in zip(axes, GROUPS.items()):
        long = any(summary.set_index("material").loc[n, "t95_s"] > 120 for n in names)
        unit, div = ("min", 60.0) if long else ("s", 1.0)
        for name in names:
            c = curves[curves.material == name]
            (line,) = ax.plot(c.t_s / div, c.delta_r_um, lw=2, label=f"{name} (model)")
            table = summary.set_index("material").loc[name, "delta_r_max_table_um"]
            ax.axhline(table, color=line.get_color(), ls=":", lw=1)
        ax.set_title(title)
        ax.set_xlabel(f"time t [{unit}]")
        ax.set_ylabel(r"$\Delta r$ [$\mu$m]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(r"Single-particle swelling, Eq. 4.4 with $r_0 = D_{50}/2$ (dotted: $\Delta r^{max}$ of Table 4.2)")
    save_figure(fig, path)
    plt.close(fig)


def plot_fronts(fronts, summary, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    s = summary.set_index("formulation")
    for name in PH101_TABLETS:
        f = fronts[fronts.formulation == name]
        label = f"{s.loc[name, 'porosity_pct']:.0f} %"
        (line,) = ax.plot(f.t_s, f.L_power_law_mm, lw=2.5, label=f"{label}: power law (Table 5.6)")
        ax.plot(
            f.t_s,
            f.L_model_rh_mm,
            color=line.get_color(),
            ls="--",
            label=f"{label}: Eq. 6.1, r_c = r_h = {s.loc[name, 'r_h_um']:.1f} um",
        )
        ax.plot(
            f.t_s,
            f.L_model_fit_mm,
            color=line.get_color(),
            ls=":",
            label=f"{label}: Eq. 6.1, r_c = {s.loc[name, 'r_c_fit_um']:.1f} um (fit)",
        )
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("penetration depth L [mm]")
    ax.set_ylim(0, 2.5)
    ax.set_title("PH101 tablets: chapter-6 front (constant r_c, eps = eps0, z of Table 6.4)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax.grid(alpha=0.3)
    save_figure(fig, path)
    plt.close(fig)


def run(out: Path) -> dict:
    """Run the showcase into ``out``; returns the manifest."""
    t0 = time.perf_counter()
    out = Path(out)
    materials = params.load_materials()
    curves, sw_summary = swelling_curves(materials)
    fronts, lf_summary = liquid_fronts()
    write_csv(out / "single_particle_swelling.csv", curves)
    write_csv(out / "single_particle_summary.csv", sw_summary)
    write_csv(out / "liquid_front.csv", fronts)
    write_csv(out / "liquid_front_summary.csv", lf_summary)
    plot_swelling(curves, sw_summary, out / "single_particle_swelling.png")
    plot_fronts(fronts, lf_summary, out / "liquid_front.png")
    man = manifest(
        "demo",
        {
            "materials": sorted(materials),
            "formulations": PH101_TABLETS,
            "front_t_end_s": 60.0,
            "swelling_fraction_shown": 0.99,
        },
        wall_s=time.perf_counter() - t0,
    )
    write_json(out / "manifest.json", man)
    return {"manifest": man, "swelling": sw_summary, "fronts": lf_summary}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m campaigns.model_showcase", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder (default runs/demo)")
    args = ap.parse_args(argv)
    res = run(args.out)
    with pd.option_context("display.width", 160, "display.precision", 3):
        print("Single-particle swelling (r0 = D50/2):")
        print(res["swelling"].to_string(index=False))
        print("\nLiquid front in PH101 tablets (L at t = 10 s):")
        print(res["fronts"].to_string(index=False))
    print(
        f"\nwrote {args.out}/: single_particle_swelling.{{csv,png}}, liquid_front.{{csv,png}}, *_summary.csv, "
        "manifest.json"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
