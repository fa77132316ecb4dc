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
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import params
from params.schema import ParameterError
from params.schema import bad_parameter as _err
from params.schema import choice_parameter as _choice
from params.schema import flag_parameter as _flag
from params.schema import number_parameter as _num

from .control import CONVENTIONS, inertial_number, target_punch_force
from .counts import particle_counts

SCHEDULES = ("fast", "thesis")
PSDS = ("thesis", "measured")
STATE_FORMATS = (".xml", ".xml.bz2", ".yade.gz", ".yade")
SOURCE = "readParamsFromTable / yade-batch table"


@dataclass(frozen=True)
class CompactionConfig:
    """All inputs of one compaction run, SI units."""

    formulation: str
    out: str
    seed: int
    schedule: str
    scale: float
    die_radius: float
    sim_height: float
    pressure: float
    pressure_convention: str
    psd: str
    density_scale: float
    equal_time_scales: bool
    load_speed: float
    unload_speed: float
    approach_speed: float
    dt: float | None
    dt_safety: float
    damping: float
    fill_solid_fraction: float
    settling_steps: int
    relax_tol: float
    relax_max_steps: int
    relax_damping: float
    relax_ke_fraction: float
    check_every: int
    record_every: int
    curve_voxel_resolution: int
    voxel_resolution: int
    voxel_box_shrink_d50: float
    max_inertial_number: float
    load_inertial_number: float
    solid_height: float
    approach_solid_fraction: float
    touch_pressure_fraction: float
    unload_force_fraction: float
    threads: int
    state_format: str
    n_particles: dict
    k1: float
    kp: float
    dem_params: str
    phi_f: float | None
    kc_over_k1: float | None
    luding: dict

    def as_dict(self) -> dict:
        return asdict(self)





DEFAULTS = dict(
    formulation="PH101_e15",
    out="",
    seed=1,
    schedule="fast",
    scale=1.0,
    die_radius=None,
    sim_height=None,
    pressure=None,
    pressure_convention="sum",
    psd="thesis",
    density_scale=None,
    equal_time_scales=None,
    load_speed=None,
    unload_speed=None,
    approach_speed=0.2,
    dt=None,
    dt_safety=0.3,
    damping=None,
    fill_solid_fraction=0.30,
    settling_steps=None,
    relax_tol=0.01,
    relax_max_steps=200000,
    relax_damping=0.5,
    relax_ke_fraction=1e-3,
    check_every=50,
    record_every=500,
    curve_voxel_resolution=60,
    voxel_resolution=None,
    voxel_box_shrink_d50=None,
    max_inertial_number=0.01,
    load_inertial_number=0.008,
    approach_solid_fraction=0.5,
    touch_pressure_fraction=0.005,
    unload_force_fraction=1e-3,
    threads=1,
    state_format=".xml",
    n_particles=None,
    k1=None,
    kp=None,
    dem_params="thesis",
    phi_f=None,
    kc_over_k1=None,
)
"""Defaults of every parameter (``None``: taken from ``params/`` or the schedule)."""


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
    unknown = set(raw) - set(DEFAULTS)
    if unknown:
        k = sorted(unknown)[0]
        _err(k, raw[k], f"parameters {sorted(DEFAULTS)}", "unknown parameter")
    p = dict(DEFAULTS)
    p.update(raw)
    forms = params.load_formulations()
    if p["formulation"] not in forms:
        _err("formulation", p["formulation"], f"one of {sorted(forms)}", "unknown formulation")
    form = forms[p["formulation"]]
    dem = params.load_dem()
    mats = params.load_materials()
    schedule = _choice(p, "schedule", SCHEDULES)
    thesis = schedule == "thesis"
    for m in form.components:
        if mats[m].friction_angle is None:
            _err("formulation", p["formulation"], "formulations whose materials have a friction angle in params/materials.toml", f"material {m} has no friction_angle")
        if p["psd"] == "thesis" and m not in dem.psd:
            _err("psd", "thesis", f"'measured' for {m} (no [psd.{m}] in params/dem.toml)", "no thesis size spread for this material")
        if p["psd"] == "measured" and (mats[m].d10 is None or mats[m].d90 is None):
            _err("psd", "measured", f"'thesis' for {m} (no D10/D90 in params/materials.toml)", "no measured PSD for this material")
    scale = _num(p, "scale", 0.0, 1.0, lo_open=True)
    die_radius = _num(p, "die_radius", 0.0, 1e-2, lo_open=True, allow_none=True)
    if die_radius is None:
        die_radius = dem.die.radius * math.sqrt(scale)
    sim_height = _num(p, "sim_height", 0.0, dem.die.height / 2, lo_open=True, allow_none=True)
    if sim_height is None:
        sim_height = 1e-3  # Appendix A.2 script: particle count for a 1 mm high cylinder
    pressure = _num(p, "pressure", 0.0, 2e9, lo_open=True, allow_none=True)
    pressure = form.pressure if pressure is None else pressure
    density_scale = _num(p, "density_scale", 1.0, 1e8, allow_none=True)
    density_scale = (1.0 if thesis else 1e4) if density_scale is None else density_scale
    n_particles = p["n_particles"]
    if n_particles is not None:
        if not isinstance(n_particles, dict) or set(n_particles) != set(form.components) or not all(isinstance(v, int) and v > 0 for v in n_particles.values()):
            _err("n_particles", n_particles, f"a dict of positive integers for {sorted(form.components)}", "bad particle counts")
    max_i = _num(p, "max_inertial_number", 0.0, 1.0, lo_open=True)
    load_i = _num(p, "load_inertial_number", 0.0, 1.0, lo_open=True)
    if load_i > max_i:
        _err("load_inertial_number", load_i, f"(0, max_inertial_number = {max_i:g}]", "above the allowed inertial number")
    convention = _choice(p, "pressure_convention", CONVENTIONS)
    h_s = nominal_solid_height(p["formulation"], scale, die_radius, n_particles)
    load_speed = _num(p, "load_speed", 0.0, 10.0, lo_open=True, allow_none=True)
    if load_speed is None:
        load_speed = dem.punch.loading_speed if thesis else speed_for_inertial_number(load_i, p["formulation"], pressure, density_scale, h_s, convention)
    unload_speed = _num(p, "unload_speed", 0.0, 20.0, lo_open=True, allow_none=True)
    unload_speed = (dem.punch.unloading_speed if thesis else 2.0 * load_speed) if unload_speed is None else unload_speed
    damping = _num(p, "damping", 0.0, 1.0, hi_open=True, allow_none=True)
    damping = dem.damping.compaction if damping is None else damping
    settling = _num(p, "settling_steps", 0, 1e9, integer=True, allow_none=True)
    settling = (int(dem.timestep.settling_steps) if thesis else 0) if settling is None else settling
    dt = _num(p, "dt", 0.0, 1e-3, lo_open=True, allow_none=True)
    if thesis and dt is None:
        dt = dem.timestep.compaction
    voxel_res = _num(p, "voxel_resolution", 50, 2000, integer=True, allow_none=True)
    voxel_res = int(dem.porosity.voxel_resolution) if voxel_res is None else voxel_res
    curve_res = _num(p, "curve_voxel_resolution", 0, 2000, integer=True)
    if 0 < curve_res < 50:
        _err("curve_voxel_resolution", curve_res, "0 (off) or an integer in [50, 2000] (YADE's voxelPorosity refuses fewer than 50)")
    shrink = _num(p, "voxel_box_shrink_d50", 0.0, 10.0, allow_none=True)
    shrink = dem.porosity.box_shrink_d50 if shrink is None else shrink
    state_format = _choice(p, "state_format", STATE_FORMATS)
    dem_params = _choice(p, "dem_params", params.DEM_PARAMS)
    overrides = {
        "k1": _num(p, "k1", 0.0, 1e9, lo_open=True, allow_none=True),
        "kp": _num(p, "kp", 0.0, 1e10, lo_open=True, allow_none=True),
        "phi_f": _num(p, "phi_f", 0.0, 1.0, lo_open=True, allow_none=True),
        "kc_over_k1": _num(p, "kc_over_k1", 0.0, 10.0, allow_none=True),
    }
    luding = {}
    for m in form.components:
        if dem_params == "calibrated" and m not in dem.luding_calibrated:
            _err("dem_params", dem_params, f"'thesis', or a [luding_calibrated.{m}] table in params/dem.toml", f"no calibrated Luding parameters for {m}")
        luding[m] = luding_set(params.luding_parameters(dem_params, m), **overrides)
        if not luding[m]["k1"] < luding[m]["kp"]:
            bad = "k1" if overrides["k1"] is not None else "kp"
            _err(bad, luding[m][bad], f"k1 < kp (k1 = {luding[m]['k1']:g}, kp = {luding[m]['kp']:g} N/m for {m})", "the Luding law needs k1 < kp")
    main = max(form.components, key=form.components.get)
    k1, kp = luding[main]["k1"], luding[main]["kp"]
    cfg = CompactionConfig(
        formulation=p["formulation"],
        out=str(p["out"] or f"runs/compact_{p['formulation']}"),
        seed=_num(p, "seed", 0, 2**32 - 1, integer=True),
        schedule=schedule,
        scale=scale,
        die_radius=die_radius,
        sim_height=sim_height,
        pressure=pressure,
        pressure_convention=convention,
        psd=_choice(p, "psd", PSDS),
        density_scale=density_scale,
        equal_time_scales=(not thesis) if p["equal_time_scales"] is None else _flag(p, "equal_time_scales"),
        load_speed=load_speed,
        unload_speed=unload_speed,
        approach_speed=_num(p, "approach_speed", 0.0, 10.0, lo_open=True),
        dt=dt,
        dt_safety=_num(p, "dt_safety", 0.0, 1.0, lo_open=True),
        damping=damping,
        fill_solid_fraction=_num(p, "fill_solid_fraction", 0.05, 0.37),
        settling_steps=settling,
        relax_tol=_num(p, "relax_tol", 0.0, 1.0, lo_open=True),
        relax_max_steps=_num(p, "relax_max_steps", 0, 1e8, integer=True),
        relax_damping=_num(p, "relax_damping", 0.0, 1.0, hi_open=True),
        relax_ke_fraction=_num(p, "relax_ke_fraction", 0.0, 1.0, lo_open=True),
        check_every=_num(p, "check_every", 1, 1e6, integer=True),
        record_every=_num(p, "record_every", 1, 1e8, integer=True),
        curve_voxel_resolution=curve_res,
        voxel_resolution=voxel_res,
        voxel_box_shrink_d50=shrink,
        max_inertial_number=max_i,
        load_inertial_number=load_i,
        solid_height=h_s,
        approach_solid_fraction=_num(p, "approach_solid_fraction", 0.0, 0.64, lo_open=True),
        touch_pressure_fraction=_num(p, "touch_pressure_fraction", 0.0, 0.5),
        unload_force_fraction=_num(p, "unload_force_fraction", 0.0, 0.1),
        threads=_num(p, "threads", 1, 64, integer=True),
        state_format=state_format,
        n_particles=n_particles,
        k1=k1,
        kp=kp,
        dem_params=dem_params,
        phi_f=overrides["phi_f"],
        kc_over_k1=overrides["kc_over_k1"],
        luding=luding,
    )
    if cfg.record_every % cfg.check_every:
        _err("record_every", cfg.record_every, f"a multiple of check_every = {cfg.check_every}", "not a multiple")
    i_pred = predicted_inertial_number(cfg)
    if i_pred > cfg.max_inertial_number:
        _err(
            "load_speed",
            cfg.load_speed,
            f"a combination with I = 2 v / H * d * sqrt(rho * density_scale / p) <= max_inertial_number = {cfg.max_inertial_number} "
            f"(H = solid height {1e3 * h_s:.3f} mm / {BED_SOLID_FRACTION}, p = {P_FRACTION:g} of the per-punch target)",
            f"inertial number {i_pred:.3g} too large (density_scale = {cfg.density_scale:g}); lower load_speed or density_scale",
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
"""Share of the per-punch target pressure at which the inertial number is predicted (its largest value while loading)."""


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


def speed_for_inertial_number(inertial: float, formulation: str, pressure: float, density_scale: float, solid_height: float, convention: str = "sum") -> float:
    """Punch speed [m/s] at which :func:`predicted_inertial_number` equals ``inertial``.

    ``v = I H / (2 d) sqrt(p / rho)`` with ``H`` the bed height at :data:`BED_SOLID_FRACTION`,
    ``p`` :data:`P_FRACTION` of the per-punch target pressure [Pa] and ``rho`` the scaled density.
    """
    d, rho = _mix(formulation)
    return inertial / (_loading_strain_rate_per_speed(solid_height) * d * math.sqrt(rho * density_scale / _loading_pressure(pressure, convention)))


def predicted_inertial_number(cfg: CompactionConfig) -> float:
    """Inertial number of the loading stage (the pre-run check), ``I = gamma_dot d sqrt(rho / p)``.

    ``gamma_dot = 2 v / H`` with ``H`` the bed height at :data:`BED_SOLID_FRACTION`, ``p`` at
    :data:`P_FRACTION` of the per-punch target; close to the largest ``I`` measured while loading
    above 10 % of the target (the run logs it).
    """
    d, rho = _mix(cfg.formulation)
    return inertial_number(
        _loading_strain_rate_per_speed(cfg.solid_height) * cfg.load_speed, d, rho * cfg.density_scale, _loading_pressure(cfg.pressure, cfg.pressure_convention)
    )
