"""Validated configuration of a compaction run (checked before YADE builds anything).

``yade_scripts/compact.py`` passes the ``readParamsFromTable`` values here; a
bad value raises :class:`params.ParameterError` naming the parameter, its value
and the allowed range, so nothing is simulated or written.

Schedules
---------
``fast`` (default): loose fill built directly (random sequential addition),
punches approach at ``approach_speed`` until the solid fraction between them
reaches ``approach_solid_fraction`` (0.5, below random loose packing, so the
bed is not yet loaded); then, as long as a punch carries less than
``touch_pressure_fraction`` of the target, they close at 2.5 ``load_speed``,
and finally press at
``load_speed`` with particle densities scaled by ``density_scale`` (a larger
stable time step; with ``equal_time_scales`` (default) a material of smaller
particles - CCS - is scaled further, so that its smallest sphere is as heavy
as the main material's and does not set a shorter time step).  Unless ``load_speed`` is given, it is chosen so that the
predicted inertial number is ``load_inertial_number`` (see
:func:`predicted_inertial_number`): quasi-staticity is a matter of ``I``, not
of speed, so a thick tablet may close faster than a thin one at the same
``I`` (the schedule benchmark checks the default ``I`` against the thesis
schedule).  The inertial number is checked before the run and logged during
it.  After ejection both schedules relax the free tablet with local
damping ``relax_damping`` (0.5) until the unbalanced force is below
``relax_tol`` *and* the kinetic energy has fallen below ``relax_ke_fraction``
of its peak after ejection: with the compaction damping of 0.1 and the
unbalanced-force test alone, a tablet ejected at real density was measured
still breathing radially (voxel porosity swinging between 21 and 24 %) when
the test passed.  ``thesis``: the Appendix A.2 schedule - real densities, ``dt`` from
``params/dem.toml`` (1e-8 s), gravity settling for ``settling_steps``, punches
at 0.02 m/s placed 0.1 mm from the bed - kept to measure the speed-up against.

Speed (issue 19).  ``dt_safety`` = 0.40 of the stable step (was 0.3) and
``load_inertial_number`` = 0.012 (was 0.008; ``max_inertial_number`` 0.015, was 0.01).  Measured against the
old numerics on the same loose fills (``python -m benchmarks.speed_scan --compaction``, ``docs/decisions.md``):
0.45 / 0.012 took 6,400 DEM steps instead of 12,100 for PH101 + 5 % CCS at thesis scale (in-tablet porosity
+0.04 points) and at 0.33 scale (-0.09 points), but left PH101 22 % at 0.33 scale (106 MPa) 0.36 points looser,
outside issue 19's 0.3-point criterion (the old numerics with a 3 % shorter step: 0.00 points, so this is the
numerics, not noise).  0.40 / 0.012 gave +0.23 points there with 7,200 instead of 12,400 steps; 0.40 was
chosen after those results (the levels 0.30 / 0.012: +0.26, 0.45 / 0.008: +0.29 were measured beside it).
"""

from __future__ import annotations

import math
from dataclasses import asdict, make_dataclass

import params
from params.schema import Declaration, Param, ParameterError, Range
from params.schema import bad_parameter as _err

from .control import CONVENTIONS, inertial_number, target_punch_force
from .counts import particle_counts

SCHEDULES = ("fast", "thesis")
PSDS = ("thesis", "measured")
STATE_FORMATS = (".xml", ".xml.bz2", ".yade.gz", ".yade")
SOURCE = "readParamsFromTable / yade-batch table"
MIN_SOLID_HEIGHT_D50 = 1.0
"""Thinnest bed compaction accepts: its solid, compressed to zero porosity, at least this many main-material D50
high (about two layers of spheres).  A rule, not a measurement: 600 spheres of PH101 + 5 % CCS in the default 1 mm
die are 0.6 D50 (less than one layer); the punches' first touch reached the target force within 50 DEM steps at
100 and at 160 MPa, the "tablet" fell apart at ejection and the relaxation ran into its 200,000-step cap.  The
smallest test tablets (120 spheres in a 0.25 mm die) are 2.0 D50 and compact well, the demo tablet 2.3."""


N, INT, C, F, V = "number", "integer", "choice", "flag", "value"
PARAMETERS = Declaration(
    formulation=Param("PH101_e15", V, doc="formulation of params/formulations.toml (Table 5.3)"),
    formulation_file=Param(
        "", "path", doc="a formulation file of your own (docs/formulations.md); replaces formulation"
    ),
    out=Param("", "path", doc="run folder (default runs/compact_<formulation>)"),
    overwrite=Param(False, F, doc="replace a finished run in out (moved aside to <out>.replaced-<UTC time> first)"),
    resume=Param(False, F, doc="continue an interrupted run from its newest checkpoint (same parameters)"),
    checkpoint_every_s=Param(
        120.0, N, 0.0, 1e6, unit="s", doc="wall time between checkpoints (0: none); resume=1 continues from one"
    ),
    seed=Param(1, INT, 0, 2**32 - 1, doc="seed of the loose fill"),
    schedule=Param("fast", C, choices=SCHEDULES, doc="the fast default schedule, or the Appendix A.2 schedule"),
    scale=Param(
        1.0, N, 0.0, 1.0, lo_open=True, doc="particle count relative to the thesis's (the die area scales with it)"
    ),
    die_radius=Param(
        None,
        N,
        0.0,
        1e-2,
        lo_open=True,
        unit="m",
        doc="die radius (default: params/dem.toml's times sqrt(scale), or with n_particles times the square root of "
        "their total over the thesis rule's count: the thesis's tablet height either way)",
    ),
    sim_height=Param(
        None,
        N,
        0.0,
        None,
        lo_open=True,
        unit="m",
        doc="height of the cylinder the particle count is for (default 1 mm, the Appendix A.2 rule)",
    ),
    pressure=Param(
        None, N, 0.0, 2e9, lo_open=True, unit="Pa", doc="compaction pressure (default: the formulation's, Table 5.3)"
    ),
    pressure_convention=Param(
        "sum", C, choices=CONVENTIONS, doc="pressure as (F_upper + F_lower) / A (thesis) or per punch"
    ),
    psd=Param("thesis", C, choices=PSDS, doc="size spread: the thesis's DEM distribution, or the measured D10/D50/D90"),
    density_scale=Param(None, N, 1.0, 1e8, doc="density factor of the pressing (default 1e4 fast, 1 thesis)"),
    equal_time_scales=Param(
        None, F, doc="scale a material of smaller spheres further, to the main material's time step"
    ),
    load_speed=Param(
        None, N, 0.0, 10.0, lo_open=True, unit="m/s", doc="punch speed while pressing (default: load_inertial_number)"
    ),
    unload_speed=Param(
        None, N, 0.0, 20.0, lo_open=True, unit="m/s", doc="punch speed while unloading (default 2 load_speed)"
    ),
    approach_speed=Param(0.2, N, 0.0, 10.0, lo_open=True, unit="m/s", doc="punch speed before the bed is reached"),
    dt=Param(
        None,
        N,
        0.0,
        1e-3,
        lo_open=True,
        unit="s",
        doc="DEM step (default: dt_safety of the stable step; thesis 1e-8 s)",
    ),
    dt_safety=Param(0.40, N, 0.0, 1.0, lo_open=True, doc="DEM step as a fraction of the stable step"),
    damping=Param(None, N, 0.0, 1.0, hi_open=True, doc="local damping of the pressing (default: Table 5.5)"),
    fill_solid_fraction=Param(0.30, N, 0.05, 0.37, doc="solid fraction of the loose fill"),
    settling_steps=Param(None, INT, 0, 1e9, doc="gravity settling steps (default: the thesis schedule's, else 0)"),
    relax_tol=Param(
        0.01, N, 0.0, 1.0, lo_open=True, doc="the relaxation after ejection ends below this unbalanced force"
    ),
    relax_max_steps=Param(200000, INT, 0, 1e8, doc="DEM steps of the relaxation after ejection at most"),
    relax_damping=Param(0.5, N, 0.0, 1.0, hi_open=True, doc="local damping of the relaxation after ejection"),
    relax_ke_fraction=Param(
        1e-3, N, 0.0, 1.0, lo_open=True, doc="... and once the kinetic energy is below this share of its peak"
    ),
    check_every=Param(50, INT, 1, 1e6, doc="DEM steps between controller checks"),
    record_every=Param(500, INT, 1, 1e8, doc="DEM steps between rows of compaction.csv (a multiple of check_every)"),
    curve_voxel_resolution=Param(60, INT, 0, 2000, doc="voxelPorosity resolution of the curve rows (0: off)"),
    voxel_resolution=Param(
        None, INT, 50, 2000, doc="voxelPorosity resolution of the final porosity (default: params/dem.toml)"
    ),
    voxel_box_shrink_d50=Param(
        None, N, 0.0, 10.0, doc="voxel box shrink per face, in main-material D50 (default: params/dem.toml)"
    ),
    max_inertial_number=Param(0.015, N, 0.0, 1.0, lo_open=True, doc="largest predicted inertial number a run may have"),
    load_inertial_number=Param(0.012, N, 0.0, 1.0, lo_open=True, doc="inertial number the default load_speed aims at"),
    approach_solid_fraction=Param(
        0.5, N, 0.0, 0.64, lo_open=True, doc="solid fraction between the punches that ends the approach"
    ),
    touch_pressure_fraction=Param(
        0.005, N, 0.0, 0.5, doc="share of the target pressure below which the punches close fast"
    ),
    unload_force_fraction=Param(1e-3, N, 0.0, 0.1, doc="unloading ends below this share of the peak punch force"),
    unload_clearance=Param(
        "tablet",
        C,
        choices=("tablet", "all"),
        doc="the upper punch is clear once above the tablet without the spheres stuck to it (tablet), or above every "
        "sphere (all: before issue 19, which waited for stuck spheres to let go)",
    ),
    threads=Param(1, INT, 1, 64, doc="threads YADE runs on (fixed at start-up: yade -j)"),
    state_format=Param(".xml", C, choices=STATE_FORMATS, doc="format of the saved state"),
    n_particles=Param(None, V, doc="particle count per material (default: the Appendix A.2 rule times scale)"),
    k1=Param(
        None, N, 0.0, 1e9, lo_open=True, unit="N/m", doc="Luding loading stiffness override (default: dem_params)"
    ),
    kp=Param(
        None, N, 0.0, 1e10, lo_open=True, unit="N/m", doc="Luding plastic stiffness override (default: dem_params)"
    ),
    dem_params=Param("thesis", C, choices=params.DEM_PARAMS, doc="named Luding set of params/dem.toml"),
    phi_f=Param(None, N, 0.0, 1.0, lo_open=True, doc="Luding plasticity depth override (default: dem_params)"),
    kc_over_k1=Param(None, N, 0.0, 10.0, doc="Luding adhesion stiffness ratio override (default: dem_params)"),
)
"""Every parameter of a compaction run, declared once (``None`` defaults: taken from ``params/`` or the schedule)."""

DEFAULTS = PARAMETERS.defaults
"""Defaults of every parameter (what ``readParamsFromTable`` is given)."""

CompactionConfig = make_dataclass(
    "CompactionConfig",
    PARAMETERS.fields({"formulation": str, "out": str, "n_particles": dict})
    + [("solid_height", float), ("luding", dict)],
    frozen=True,
    namespace={
        "as_dict": lambda self: asdict(self),
        "__doc__": "All inputs of one compaction run, SI units: :data:`PARAMETERS`, the nominal solid height [m] and "
        "the resolved Luding set per material (``k1``, ``kp``: the main material's).",
    },
)
CompactionConfig.__module__ = __name__


def validate(raw: dict, source: str = SOURCE) -> CompactionConfig:
    """Check every parameter and fill schedule-dependent defaults (see :func:`_validate`).

    Errors are :class:`ParameterError` prefixed with ``compaction parameters (source)``.
    """
    try:
        return _validate(raw)
    except ParameterError as exc:
        raise ParameterError(f"compaction parameters ({source}): {exc}") from None


def _validate(raw: dict) -> CompactionConfig:
    """Check every parameter and fill schedule-dependent defaults.

    Parameters
    ----------
    raw : dict
        Parameter values by name (unknown names are errors).

    Returns
    -------
    CompactionConfig
    """
    p = PARAMETERS.check(raw)
    if p["formulation_file"]:  # laid over the library for this process: every table lookup below sees it
        if p["formulation"] != DEFAULTS["formulation"]:
            _err("formulation", p["formulation"], "left out when formulation_file is given", "given twice")
        ff = params.use_formulation_file(p["formulation_file"])
        p["formulation"] = ff.formulation.name
        p["formulation_file"] = str(ff.path)
    forms = params.load_formulations()
    if not isinstance(p["formulation"], str) or p["formulation"] not in forms:
        _err("formulation", p["formulation"], f"one of {sorted(forms)}", "unknown formulation")
    form = forms[p["formulation"]]
    dem = params.load_dem()
    mats = params.load_materials()
    schedule = p["schedule"]
    thesis = schedule == "thesis"
    for m in form.components:
        if mats[m].friction_angle is None:
            _err(
                "formulation",
                p["formulation"],
                "formulations whose materials have a friction angle in params/materials.toml",
                f"material {m} has no friction_angle",
            )
        if p["psd"] == "thesis" and m not in dem.psd:
            _err(
                "psd",
                "thesis",
                f"'measured' for {m} (no [psd.{m}] in params/dem.toml)",
                "no thesis size spread for this material",
            )
        if p["psd"] == "measured" and (mats[m].d10 is None or mats[m].d90 is None):
            _err(
                "psd",
                "measured",
                f"'thesis' for {m} (no D10/D90 in params/materials.toml)",
                "no measured PSD for this material",
            )
    scale = p["scale"]
    die_radius = p["die_radius"]
    n_given = p["n_particles"] if isinstance(p["n_particles"], dict) else None
    sim_height = p["sim_height"]
    if sim_height is not None and sim_height > dem.die.height / 2:
        _err("sim_height", sim_height, Range(0.0, dem.die.height / 2, lo_open=True).text())
    if sim_height is None:
        sim_height = 1e-3  # Appendix A.2 script: particle count for a 1 mm high cylinder
    pressure = form.pressure if p["pressure"] is None else p["pressure"]
    if not math.isfinite(pressure):  # a formulation file with a target porosity only
        _err(
            "pressure",
            None,
            "a pressure in Pa (the formulation file gives a target porosity only: python -m tablet searches the "
            "pressure for it)",
            "no compaction pressure",
        )
    density_scale = (1.0 if thesis else 1e4) if p["density_scale"] is None else p["density_scale"]
    n_particles = p["n_particles"]
    if n_particles is not None:
        if (
            not isinstance(n_particles, dict)
            or set(n_particles) != set(form.components)
            or not all(isinstance(v, int) and v > 0 for v in n_particles.values())
        ):
            _err(
                "n_particles",
                n_particles,
                f"a dict of positive integers for {sorted(form.components)}",
                "bad particle counts",
            )
    if die_radius is None:  # the die area follows the particle count, so that the tablet keeps the thesis's height
        if n_given:
            rule = sum(run_counts(p["formulation"], 1.0)[0].values())
            die_radius = dem.die.radius * math.sqrt(sum(n_given.values()) / rule)
        else:
            die_radius = dem.die.radius * math.sqrt(scale)
    h_s = nominal_solid_height(p["formulation"], scale, die_radius, n_particles)
    d50 = params.main_d50(p["formulation"])
    if h_s < MIN_SOLID_HEIGHT_D50 * d50:
        _err(
            "die_radius" if p["die_radius"] is not None else "n_particles",
            p["die_radius"] if p["die_radius"] is not None else n_particles,
            f"a die radius of at most {die_radius * math.sqrt(h_s / (MIN_SOLID_HEIGHT_D50 * d50)) * 1e6:.0f} um for "
            f"these particles (or more particles): at least {MIN_SOLID_HEIGHT_D50:g} D50 of solid height",
            f"the bed would be {h_s * 1e6:.0f} um of solid ({h_s / d50:.2g} D50 = {d50 * 1e6:.0f} um) in a die of "
            f"radius {die_radius * 1e6:.0f} um: a layer of spheres, not a tablet",
        )
    max_i, load_i = p["max_inertial_number"], p["load_inertial_number"]
    if load_i > max_i:
        _err(
            "load_inertial_number", load_i, f"(0, max_inertial_number = {max_i:g}]", "above the allowed inertial number"
        )
    convention = p["pressure_convention"]
    load_speed = p["load_speed"]
    if load_speed is None:
        load_speed = (
            dem.punch.loading_speed
            if thesis
            else speed_for_inertial_number(load_i, p["formulation"], pressure, density_scale, h_s, convention)
        )
    unload_speed = p["unload_speed"]
    unload_speed = (dem.punch.unloading_speed if thesis else 2.0 * load_speed) if unload_speed is None else unload_speed
    damping = dem.damping.compaction if p["damping"] is None else p["damping"]
    settling = p["settling_steps"]
    settling = (int(dem.timestep.settling_steps) if thesis else 0) if settling is None else settling
    dt = p["dt"]
    if thesis and dt is None:
        dt = dem.timestep.compaction
    voxel_res = int(dem.porosity.voxel_resolution) if p["voxel_resolution"] is None else p["voxel_resolution"]
    curve_res = p["curve_voxel_resolution"]
    if 0 < curve_res < 50:
        _err(
            "curve_voxel_resolution",
            curve_res,
            "0 (off) or an integer in [50, 2000] (YADE's voxelPorosity refuses fewer than 50)",
        )
    shrink = dem.porosity.box_shrink_d50 if p["voxel_box_shrink_d50"] is None else p["voxel_box_shrink_d50"]
    if shrink * d50 >= die_radius:  # the voxel box (the tablet's extent shrunk per face) would be empty: NaN porosities
        _err(
            "voxel_box_shrink_d50",
            shrink,
            f"a value below {die_radius / d50:.3g} for a die radius of {die_radius * 1e6:.0f} um "
            f"(D50 = {d50 * 1e6:.0f} um)",
            "the shrunk voxel box would be empty",
        )
    dem_params = p["dem_params"]
    overrides = {k: p[k] for k in ("k1", "kp", "phi_f", "kc_over_k1")}
    luding = {}
    for m in form.components:
        if dem_params == "calibrated" and m not in dem.luding_calibrated:
            _err(
                "dem_params",
                dem_params,
                f"'thesis', or a [luding_calibrated.{m}] table in params/dem.toml",
                f"no calibrated Luding parameters for {m}",
            )
        luding[m] = luding_set(params.luding_parameters(dem_params, m), **overrides)
        if not luding[m]["k1"] < luding[m]["kp"]:
            bad = "k1" if overrides["k1"] is not None else "kp"
            _err(
                bad,
                luding[m][bad],
                f"k1 < kp (k1 = {luding[m]['k1']:g}, kp = {luding[m]['kp']:g} N/m for {m})",
                "the Luding law needs k1 < kp",
            )
    main = form.main_material
    cfg = CompactionConfig(
        **{
            **p,
            "out": str(p["out"] or f"runs/compact_{p['formulation']}"),
            "die_radius": die_radius,
            "sim_height": sim_height,
            "pressure": pressure,
            "density_scale": density_scale,
            "equal_time_scales": (not thesis) if p["equal_time_scales"] is None else p["equal_time_scales"],
            "load_speed": load_speed,
            "unload_speed": unload_speed,
            "dt": dt,
            "damping": damping,
            "settling_steps": settling,
            "voxel_resolution": voxel_res,
            "voxel_box_shrink_d50": shrink,
            "solid_height": h_s,
            "k1": luding[main]["k1"],
            "kp": luding[main]["kp"],
            "luding": luding,
        }
    )
    if cfg.record_every % cfg.check_every:
        _err("record_every", cfg.record_every, f"a multiple of check_every = {cfg.check_every}", "not a multiple")
    i_pred = predicted_inertial_number(cfg)
    if i_pred > cfg.max_inertial_number:
        _err(
            "load_speed",
            cfg.load_speed,
            "a combination with I = 2 v / H * d * sqrt(rho * density_scale / p) "
            f"<= max_inertial_number = {cfg.max_inertial_number} "
            f"(H = solid height {1e3 * h_s:.3f} mm / {BED_SOLID_FRACTION}, p = {P_FRACTION:g} of the per-punch target)",
            f"inertial number {i_pred:.3g} too large (density_scale = {cfg.density_scale:g}); "
            "lower load_speed or density_scale",
        )
    return cfg


def luding_set(record, k1=None, kp=None, phi_f=None, kc_over_k1=None) -> dict:
    """The contact parameters of one material, SI: ``k1``, ``kp``, ``kc``, ``ks`` [N/m], ``phi_f`` [-], ``g0`` [N s/m].

    ``record`` is a Luding record of ``params/dem.toml`` (:func:`params.luding_parameters`); an override
    that is not ``None`` replaces its value (``kc`` and ``ks`` follow ``k1`` through their ratios).
    """
    k1 = record.k1 if k1 is None else k1
    return {
        "k1": float(k1),
        "kp": float(record.kp if kp is None else kp),
        "kc": float((record.kc_over_k1 if kc_over_k1 is None else kc_over_k1) * k1),
        "ks": float(record.ks_over_k1 * k1),
        "phi_f": float(record.phi_f if phi_f is None else phi_f),
        "g0": float(record.g0),
    }


BED_SOLID_FRACTION = 0.6
"""Solid fraction assumed for the bed in the inertial-number prediction (early loading)."""
P_FRACTION = 0.1
"""Share of the per-punch target pressure at which the inertial number is predicted
(its largest value while loading)."""


def _mix(formulation: str) -> tuple[float, float]:
    """Mass-weighted mean D50 [m] and true density [kg/m^3] of a formulation's materials."""
    form = params.load_formulation(formulation)
    mats = params.load_materials()
    d = sum(w * params.dem_d50(m) for m, w in form.components.items())
    rho = sum(w * mats[m].true_density for m, w in form.components.items())
    return d, rho


def run_counts(formulation: str, scale: float, n_particles: dict | None = None) -> tuple[dict, dict]:
    """Particle count and mean DEM radius [m] per material of a run.

    ``n_particles`` if given, else the Appendix A.2 rule (:func:`compaction.particle_counts`)
    times ``scale``, at least one sphere per material.
    """
    form = params.load_formulation(formulation)
    mats = params.load_materials()
    mean_r = {m: params.dem_d50(m) / 2 for m in form.components}
    if n_particles:
        return dict(n_particles), mean_r
    counts = particle_counts(form.components, {m: mats[m].true_density for m in form.components}, mean_r, form.porosity)
    return {m: max(1, int(round(n * scale))) for m, n in counts.items()}, mean_r


def nominal_solid_height(formulation: str, scale: float, die_radius: float, n_particles: dict | None = None) -> float:
    """Height [m] of the run's solid compressed to zero porosity in the die, ``sum N_i v(r_i) / (pi R^2)``.

    Counts of :func:`run_counts`, sphere volumes at the mean DEM radius (the radius spread adds
    ``fuzz^2``, about 3 %).
    """
    counts, mean_r = run_counts(formulation, scale, n_particles)
    volume = sum(n * 4.0 / 3.0 * math.pi * mean_r[m] ** 3 for m, n in counts.items())
    return volume / (math.pi * die_radius**2)


def _loading_strain_rate_per_speed(solid_height: float) -> float:
    """``gamma_dot / v`` [1/m] of two punches closing at ``v`` each on a bed at :data:`BED_SOLID_FRACTION`."""
    return 2.0 * BED_SOLID_FRACTION / solid_height


def _loading_pressure(pressure: float, convention: str = "sum") -> float:
    return P_FRACTION * target_punch_force(pressure, 1.0, convention)


def speed_for_inertial_number(
    inertial: float,
    formulation: str,
    pressure: float,
    density_scale: float,
    solid_height: float,
    convention: str = "sum",
) -> float:
    """Punch speed [m/s] at which :func:`predicted_inertial_number` equals ``inertial``.

    ``v = I H / (2 d) sqrt(p / rho)`` with ``H`` the bed height at :data:`BED_SOLID_FRACTION`,
    ``p`` :data:`P_FRACTION` of the per-punch target pressure [Pa] and ``rho`` the scaled density.
    """
    d, rho = _mix(formulation)
    return inertial / (
        _loading_strain_rate_per_speed(solid_height)
        * d
        * math.sqrt(rho * density_scale / _loading_pressure(pressure, convention))
    )


def predicted_inertial_number(cfg: CompactionConfig) -> float:
    """Inertial number of the loading stage (the pre-run check), ``I = gamma_dot d sqrt(rho / p)``.

    ``gamma_dot = 2 v / H`` with ``H`` the bed height at :data:`BED_SOLID_FRACTION`, ``p`` at
    :data:`P_FRACTION` of the per-punch target; close to the largest ``I`` measured while loading
    above 10 % of the target (the run logs it).
    """
    d, rho = _mix(cfg.formulation)
    return inertial_number(
        _loading_strain_rate_per_speed(cfg.solid_height) * cfg.load_speed,
        d,
        rho * cfg.density_scale,
        _loading_pressure(cfg.pressure, cfg.pressure_convention),
    )


RESUME_MAY_CHANGE = frozenset({"out", "threads", "resume", "overwrite", "checkpoint_every_s"})

PREDATES = {"unload_clearance": "all"}
"""What compact.py did before a parameter existed: a run whose manifest lacks the key ran with this value."""
"""Parameters a resumed compaction may give differently from the run it continues; all others define the run."""


def resume_conflicts(previous: dict, current: dict) -> list[tuple[str, object, object]]:
    """``(key, previous, current)`` of every parameter outside :data:`RESUME_MAY_CHANGE` that differs."""
    from runfolder.manifest import same_parameters

    return [
        (k, previous.get(k), v)
        for k, v in current.items()
        if k not in RESUME_MAY_CHANGE and not same_parameters(previous, {k: v}, ignore=())
    ]
