"""Liquid uptake, swelling and break-up of a compacted DEM tablet (thesis 5.2.3, 6.2.2, Appendix A.2.1/A.2.2).

Run ``yade -n -x yade_scripts/disintegrate.py`` (the default compaction folder
``runs/compact_PH101_e15``) or through yade-batch; parameters come from
``readParamsFromTable`` (all of them, with defaults and ranges, in
``disintegration/config.py``) and are validated before YADE builds anything.

The compact is reloaded, punches and die removed, gravity off.  Pore cells
come from a triangulation of the particle centres (``liquid/cells.py``; it
replaces ``TwoPhaseFlowEngine.initialization()``, which cannot re-triangulate
in this YADE build - see there), so no boundary walls are needed; a domain
``domain_margin`` tablet sizes around the tablet bounds where particles may go.  The liquid enters through
the top face; the reference surface is the top particle centre plus the mean
radius, fixed at t = 0 (as the appendix scripts).  A particle is wetted when
the front passes its centre and then swells by the exact solution of
Eq. 5.4-5.5 with ``D_eff = f_w D``; mass and the three inertia components are
scaled by ``f^3`` and ``f^5``.  Growth alone does not make YADE's collider run
(see ``tests/test_disintegration_yade.py``): after each radius update the body
count is changed (a masked helper body appended and erased), which forces it.

Schemes (``scheme``): ``quasistatic`` macro steps with relaxation (default) or
the thesis's ``realtime`` stepping; see ``disintegration/config.py``.
Outputs: docs/run_format.md.  Exit codes: 0 done, 2 bad parameters, 3 the
simulation became invalid (NaN, exploding speeds, particles leaving the
domain; the last good checkpoint is kept), 1 other errors.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.realpath(sys.argv[0]))))

import json  # noqa: E402
import math  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yade.config  # noqa: E402
from yade import O, export, utils  # noqa: E402
from yade.wrapper import (  # noqa: E402
    Bo1_Sphere_Aabb,
    ForceResetter,
    Ig2_Sphere_Sphere_ScGeom,
    InsertionSortCollider,
    InteractionLoop,
    Ip2_LudingMat_LudingMat_LudingPhys,
    Law2_ScGeom_LudingPhys_Basic,
    NewtonIntegrator,
    Sphere,
)

import params  # noqa: E402
from analysis.curves import normalised_time  # noqa: E402
from analysis.fragments import fragment_summary  # noqa: E402
from analysis.outputs import ProgressLog, atomic_path, git_commit, manifest, write_csv, write_json  # noqa: E402
from analysis.probes import probe_displacement, probe_height, select_probes, still_attached  # noqa: E402
from analysis.voxels import box_outside_fraction, porosity_inside_cylinder  # noqa: E402
from disintegration.checkpoint import latest_checkpoint, read_checkpoint, write_checkpoint  # noqa: E402
from disintegration.config import DEFAULTS, RESUME_MAY_CHANGE, SCHEME_REVISION, resume_conflicts, validate  # noqa: E402
from disintegration.fronts import ModelFront, PowerLawFront  # noqa: E402
from disintegration.macro import ParticleSwelling, StopRule, choose_interval, relaxation_converged, stop_measure_series  # noqa: E402
from liquid.cells import pore_cells as triangulate  # noqa: E402
from liquid.front import FrontIntegrator, PowerLaw  # noqa: E402
from liquid.pores import FrontPoreState, PoreSampling, wetted_porosity  # noqa: E402
from params import ParameterError  # noqa: E402
from swelling.surface import available_surface_fraction  # noqa: E402
from yade_scripts.bridge import Spheres, check_threads, contact_arrays, force_collider_rerun, save_state, sphere_arrays, sphere_ids, vector_rows  # noqa: E402


class InvalidSimulation(RuntimeError):
    """The packing became invalid; the run stops and keeps its last good checkpoint."""


utils.readParamsFromTable(noTableOk=True, **DEFAULTS)
from yade.params import table  # noqa: E402

raw = {k: getattr(table, k) for k in DEFAULTS}
if not raw["out"] and os.environ.get("YADE_BATCH"):
    raw["out"] = f"runs/disintegrate_{O.tags['description'] or O.tags['d.id']}"
try:
    cfg = validate(raw, source=os.environ.get("YADE_BATCH") or "readParamsFromTable defaults")
    OUT = Path(cfg.out)
    FINISHED = (OUT / "manifest.json").exists()
    if FINISHED and not (cfg.resume or cfg.extend):
        raise ParameterError(f"out = {cfg.out!r}: a finished run is already there; allowed: a new folder, resume=1 (which then does nothing) or extend=1 (continue it from its kept checkpoint)")
    if FINISHED and cfg.extend and latest_checkpoint(OUT) is None:
        raise ParameterError(f"extend = 1: {OUT} has no kept checkpoint (it finished with keep_checkpoint = 0 or before finished runs kept one); allowed: resume=1 on an unfinished run, or a new run")
except ParameterError as exc:
    print(f"ERROR: {exc}", file=sys.stderr)
    sys.exit(2)

if FINISHED and not cfg.extend:
    print(f"{OUT}: run already complete (manifest.json present); nothing to do")
    sys.exit(0)

OUT.mkdir(parents=True, exist_ok=True)
(OUT / "snapshots").mkdir(exist_ok=True)
log = ProgressLog(OUT / "log.txt")
T_START = time.time()
START_COMMIT = git_commit()  # the code this process runs (HEAD may move before it ends)
comp_man = json.loads((Path(cfg.state) / "manifest.json").read_text())
MATERIAL_NAMES = list(comp_man["material_names"])
form = params.load_formulation(cfg.formulation)
mats = params.load_materials()
dem = params.load_dem()
liq = params.load_liquid()
rho_w = params.water_density()
main_mat = MATERIAL_NAMES[int(np.argmax([form.components[m] for m in MATERIAL_NAMES]))]
D50 = dem.psd[main_mat].dem_d50 if main_mat in dem.psd else mats[main_mat].d50
D_MAIN = mats[main_mat].diffusivity
rules = PoreSampling.from_params(liq.front_model)
resume_from = latest_checkpoint(OUT) if (cfg.resume or cfg.extend) else None
if (cfg.resume or cfg.extend) and resume_from is None:
    log("resume=1 but no complete checkpoint in the run folder: starting from the compact")
if resume_from:
    arrays, meta, ts_prev = read_checkpoint(resume_from)
    if "parameters" in meta:  # only how long, when to stop, what to write and threads may change (config.RESUME_MAY_CHANGE)
        bad = resume_conflicts(meta["parameters"], cfg.as_dict())
        if bad:
            msg = "; ".join(f"{k} = {b!r} (the run has {a!r})" for k, a, b in bad)
            print(f"ERROR: disintegration parameters ({cfg.out}): resuming {resume_from} with {msg}; allowed to change on resume/extend: {', '.join(sorted(RESUME_MAY_CHANGE))}", file=sys.stderr)
            sys.exit(2)
    else:
        log(f"{resume_from} predates parameter checks on resume: its parameters are not compared with these")
    if FINISHED:  # extend = 1: the run is unfinished again until the extension writes its manifest
        os.replace(OUT / "manifest.json", OUT / "manifest.previous.json")
        log(f"extending the finished run from its kept checkpoint at t = {float(meta['front']['time']):.4g} s; its manifest is now manifest.previous.json")

# ----------------------------------------------------------------------------- scene
O.load(str(resume_from / "state.yade.gz") if resume_from else cfg.state_file)
if not resume_from:
    for b in list(O.bodies):
        if b is not None and not isinstance(b.shape, Sphere):
            O.bodies.erase(b.id)
ids = sphere_ids()
SPH = Spheres(ids)  # the loop reads the scene through these cached states (bridge.Spheres)
pos0, rad0, _, mass0 = sphere_arrays(ids)
mat_index = np.array([MATERIAL_NAMES.index(O.bodies[int(i)].material.label) for i in ids], dtype=np.int64)


def build_engines(damping):
    fac = dem.contact_detection
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(aabbEnlargeFactor=fac.aabb_enlarge_factor)], label="collider"),
        InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=fac.interaction_detection_factor)],
            [Ip2_LudingMat_LudingMat_LudingPhys()],
            [Law2_ScGeom_LudingPhys_Basic()],
        ),
        NewtonIntegrator(damping=damping, gravity=(0, 0, 0), label="newton"),
    ]


damping = cfg.relax_damping if cfg.scheme == "quasistatic" else cfg.rt_damping
build_engines(damping)

# the domain: particles leaving it stop the run
if resume_from:
    DOMAIN_LO, DOMAIN_HI, size0 = np.array(meta["domain_lo"]), np.array(meta["domain_hi"]), float(meta["size0"])
else:
    lo0, hi0 = (pos0 - rad0[:, None]).min(axis=0), (pos0 + rad0[:, None]).max(axis=0)
    size0 = float(np.max(hi0 - lo0))
    DOMAIN_LO, DOMAIN_HI = lo0 - cfg.domain_margin * size0, hi0 + cfg.domain_margin * size0


def mass_scale_factor(radii):
    """Density scaling of the scheme: the thesis's 3/(4 r) per particle (r in m), or one explicit factor."""
    if cfg.rt_density_scale is not None:
        return np.full(radii.size, cfg.rt_density_scale)
    return 3.0 / (4.0 * radii)


def inertia_array():
    return vector_rows([st.inertia for st in SPH.states])


EQUAL_MASS = cfg.scheme == "quasistatic" and cfg.relax_mass == "equal"
if not resume_from:
    # physical masses and inertia of the compact; they grow by f^3 and f^5 (Eq. 5.10-5.12)
    PHYS_MASS0, PHYS_INERTIA0 = mass0.copy(), inertia_array()
    S = mass_scale_factor(rad0)
    inertia_scale = 15.0 / (16.0 * rad0) if cfg.rt_density_scale is None else S
    for k, i in enumerate(ids):
        b = O.bodies[int(i)]
        b.state.mass = float(b.state.mass * S[k])
        b.state.inertia = b.state.inertia * float(inertia_scale[k])
        b.state.vel = (0, 0, 0)
        b.state.angVel = (0, 0, 0)
    log(f"mass scaled per particle by {S.min():.3g}..{S.max():.3g} (thesis 3/(4r) rule)" if cfg.rt_density_scale is None else f"mass scaled by {cfg.rt_density_scale:g}")
    if EQUAL_MASS:  # numerical masses of the relaxation (config: relax_mass)
        m_num = float(min(O.bodies[int(i)].state.mass for i in ids))
        for k, i in enumerate(ids):
            b = O.bodies[int(i)]
            b.state.mass = m_num
            b.state.inertia = (0.4 * m_num * rad0[k] ** 2,) * 3
        log(f"relax_mass = equal: every sphere integrates with the DEM mass {m_num:.4g} kg and inertia 0.4 m r^2")
else:
    if "mass0_kg" not in arrays:
        log(f"ERROR: {resume_from} was written before checkpoints kept the physical masses (mass0_kg); resume it with the commit that started it ({', '.join(meta.get('git_commits', [])) or 'unknown'}) or start the run again")
        sys.exit(2)
    PHYS_MASS0, PHYS_INERTIA0 = arrays["mass0_kg"], arrays["inertia0_kg_m2"]
_, _, _, mass_now = sphere_arrays(ids)
M_NUM = float(mass_now.min())  # with relax_mass = equal: the one numerical mass of every sphere
# the compact's own Luding materials (thesis or calibrated set, see compaction.config) set the stable step
KP_MAX = max(float(m.kp) for m in O.materials if hasattr(m, "kp"))
DEM_PARAMS = comp_man["parameters"].get("dem_params", "thesis")  # compacts made before the parameter used the thesis's set
dt_crit = math.sqrt(M_NUM / KP_MAX)
O.dt = cfg.rt_dt if cfg.scheme == "realtime" else cfg.dt_safety * dt_crit
DT_START = O.dt
if O.dt > 0.5 * dt_crit:
    log(f"WARNING: dt = {O.dt:.3g} s exceeds 0.5 sqrt(m_min/kp) = {0.5 * dt_crit:.3g} s")


def update_time_step():
    """Quasi-static scheme: ``dt = dt_safety sqrt(m_min/kp)`` from the current DEM masses.

    Swelling multiplies the DEM masses by f^3, so the stable step grows during
    a run (about f^1.5 = 2x once the CCS particles have swollen).  Recomputing
    it after every radius update uses that, and makes a resumed run step like
    an uninterrupted one (the step used to be fixed by the masses at the start
    of each process).  The real-time scheme keeps the thesis's dt.
    """
    if cfg.scheme == "quasistatic" and not EQUAL_MASS:
        O.dt = cfg.dt_safety * math.sqrt(float(SPH.masses().min()) / KP_MAX)


def force_collider():
    """Growth alone does not make the collider run: force it (bridge.force_collider_rerun)."""
    force_collider_rerun(DOMAIN_HI + size0)


# ----------------------------------------------------------------------------- measurements
def tablet_box(pos, rad, mask):
    p, r = pos[mask], rad[mask]
    return (p - r[:, None]).min(axis=0), (p + r[:, None]).max(axis=0)


def voxel_porosity(start, end):
    if np.any(np.asarray(end) - np.asarray(start) <= 0):
        return math.nan
    return float(utils.voxelPorosity(int(cfg.voxel_resolution), tuple(map(float, start)), tuple(map(float, end))))


def tablet_cylinder(pos, rad, mask, lo, hi):
    """Axis (x, y) and radius [m] of the connected tablet: the middle of its extent ``lo``..``hi``, its outermost reach."""
    axis = 0.5 * (lo[:2] + hi[:2])
    p, r = pos[mask], rad[mask]
    return axis, float(np.max(np.hypot(p[:, 0] - axis[0], p[:, 1] - axis[1]) + r))


def tablet_voxel_porosity(start, end, cylinder):
    """Voxel porosity in the box, and the tablet's: with porosity_box = 'in_cylinder' without the box's share
    outside the tablet's ``cylinder`` (axis, radius: :func:`tablet_cylinder`)."""
    eps = voxel_porosity(start, end)
    if cfg.porosity_box == "thesis" or not math.isfinite(eps):
        return eps, eps
    return eps, porosity_inside_cylinder(eps, box_outside_fraction(start, end, *cylinder))


def pore_cells(pos, rad, in_tab):
    """Pore cells of the connected tablet (liquid/cells.py) whose centre lies within its particle centres' extent (thesis filter)."""
    cells = triangulate(pos[in_tab], rad[in_tab])
    c = cells.centre
    inside = np.all((c >= pos[in_tab].min(axis=0)) & (c <= pos[in_tab].max(axis=0)), axis=1)
    cells = cells.select(inside)
    return cells.centre, cells.inscribed_radius, cells.porosity, cells.volume


def geometry(with_points=False):
    """Particles and contacts; contact points only when f_w is recomputed."""
    pos, rad = SPH.positions(), SPH.radii()
    if with_points:
        pairs, points, fn, _, _ = contact_arrays(ids)
    else:
        (pairs, fn), points = SPH.contacts(), None
    return pos, rad, pairs, points, fn


# ----------------------------------------------------------------------------- state (fresh or resumed)
materials = [(mats[m].diffusivity, mats[m].q_max, mats[m].true_density) for m in MATERIAL_NAMES]
if resume_from:
    r0 = arrays["radius0_m"]
else:
    r0 = rad0.copy()
swell = ParticleSwelling(r0, mat_index, materials, rho_w)
pos, rad, pairs, points, fn = geometry(with_points=True)
if resume_from:
    swell.restore({k: arrays[k] for k in ("tau", "swell_start", "f_w")})
    probes_front, probes_back = arrays["probes_front"], arrays["probes_back"]
    Z_TOP, H0, EPS0, Z_FRONT0, Z_BACK0 = (meta[k] for k in ("z_top", "h0", "eps0", "front_probe_z0", "back_probe_z0"))
    EPS0_BOX = meta.get("eps0_box", math.nan)
    if "probe_z0_front_m" in arrays:
        PROBE_Z0_FRONT, PROBE_Z0_BACK = arrays["probe_z0_front_m"], arrays["probe_z0_back_m"]
        PROBE_LOST_FRONT, PROBE_LOST_BACK = arrays["probe_lost_front"].astype(bool), arrays["probe_lost_back"].astype(bool)
    else:  # checkpoints before per-probe start heights: every probe referred to the mean start height (the old rule)
        PROBE_Z0_FRONT, PROBE_Z0_BACK = np.full(len(probes_front), Z_FRONT0), np.full(len(probes_back), Z_BACK0)
        PROBE_LOST_FRONT, PROBE_LOST_BACK = np.zeros(len(probes_front), bool), np.zeros(len(probes_back), bool)
        log("checkpoint without per-probe start heights: probe displacements refer to the mean start height (mean-height rule)")
else:
    swell.f_w = available_surface_fraction(pos, rad, pairs, points, thesis_rules=cfg.fw_thesis_rules)
    frag0 = fragment_summary(len(ids), pairs)
    # probes and the reference surface from the connected tablet (not from a sphere knocked off it at ejection)
    probes_front, probes_back = select_probes(pos, D50, attached=frag0["in_largest"])
    Z_TOP = float(pos[frag0["in_largest"], 2].max() + rad.mean())
    lo, hi = tablet_box(pos, rad, frag0["in_largest"])
    H0 = float(hi[2] - lo[2])
    sh = cfg.voxel_box_shrink_d50 * D50
    # EPS0_BOX: the thesis's box, corners outside the tablet included; EPS0: as porosity_box says
    EPS0_BOX, EPS0 = tablet_voxel_porosity(lo + sh, hi - sh, tablet_cylinder(pos, rad, frag0["in_largest"], lo, hi))
    if not math.isfinite(EPS0):
        EPS0 = EPS0_BOX = float(comp_man["results"]["porosity_voxel_final"])
    Z_FRONT0 = probe_height(pos, probes_front)
    Z_BACK0 = probe_height(pos, probes_back)
    PROBE_Z0_FRONT, PROBE_Z0_BACK = pos[probes_front, 2].copy(), pos[probes_back, 2].copy()
    PROBE_LOST_FRONT, PROBE_LOST_BACK = np.zeros(len(probes_front), bool), np.zeros(len(probes_back), bool)
check_threads(cfg.threads, log)
log(
    f"disintegration {cfg.formulation}: {len(ids)} spheres, scheme {cfg.scheme}, front {cfg.liquid_mode}"
    + (f" (z = {cfg.z:.4g}, {cfg.z_source})" if cfg.liquid_mode == "model" else "")
    + f", eps0 = {100 * EPS0:.2f} %, H0 = {H0 * 1e6:.0f} um, dt = {O.dt:.3g} s, f_w mean {swell.f_w.mean():.3f}"
)

if cfg.liquid_mode == "power_law":
    law = liq.power_law[cfg.formulation]
    front = PowerLawFront(PowerLaw(law.a, law.b))
else:
    w = liq.water
    front = ModelFront(FrontIntegrator(EPS0, float(r0.mean()), cfg.z, w.surface_tension, w.contact_angle, w.viscosity))
pore_state = FrontPoreState(H0, rules)
# at least one swelling time of a median particle of the main material after the maximum (None: computed)
main_k = MATERIAL_NAMES.index(main_mat)
is_main = mat_index == main_k
# macro-step bound of each particle's relative radius change: radius_step for the main material, radius_step_minor for the others
RADIUS_STEP = np.where(is_main, cfg.radius_step, cfg.radius_step if cfg.radius_step_minor is None else cfg.radius_step_minor)
STOP_MIN_HOLD = cfg.stop_min_hold if cfg.stop_min_hold is not None else float(np.median(r0[is_main]) ** 2 / (float(swell.f_w[is_main].mean()) * D_MAIN))
stop_rule = StopRule(cfg.stop_hold, cfg.stop_rel_tol, STOP_MIN_HOLD)
STOP_WHAT = "swelling" if cfg.stop_measure == "front_face" else "thickness"
if cfg.stop == "max":
    log(f"stop: once the front is through and t >= max({1 + cfg.stop_hold:g} t_max, t_max + {STOP_MIN_HOLD:.3g} s), t_max of the {'front-face swelling' if cfg.stop_measure == 'front_face' else 'two-face thickness'}")
rows: list[dict] = []
snap_rows: list[dict] = []
COMMITS = [START_COMMIT]  # code of every segment of a resumed run, oldest first
REVISIONS = [SCHEME_REVISION[cfg.scheme]]  # scheme revision of every segment (config.SCHEME_REVISION)
counters = {"update": 0, "dem_steps": 0, "wall_before": 0.0, "snap_next": 0.0}
r_c = math.nan
eps_wet = EPS0
if resume_from:
    front.restore(meta["front"])
    pore_state.r_c = meta["r_c_frozen"]
    r_c, eps_wet = meta["r_c"], meta["eps_wet"]
    stop_rule.t, stop_rule.s = stop_measure_series(ts_prev.to_dict("records"), cfg.stop_measure)  # the measure may change on extend
    counters.update(meta["counters"])
    # segments written before dem_wall_s was counted: their wall time is left out of the DEM share
    counters.setdefault("dem_wall_uncounted_s", 0.0 if "dem_wall_s" in meta["counters"] else counters["wall_before"])
    rows = ts_prev.to_dict("records")
    snap_rows = list(meta["snapshots"])
    COMMITS[:0] = [c for c in meta.get("git_commits", []) if c != START_COMMIT]
    REVISIONS[:0] = meta.get("scheme_revisions", [1])  # checkpoints before revisions were recorded: 1
    log(f"resumed from {resume_from.name} at t = {front.time:.4g} s (update {counters['update']}, {len(rows)} rows)")

SWELL_TIME_S = float(np.median(r0)) ** 2 / D_MAIN  # one swelling time of a median particle [s]


def expected_end(t_bottom):
    """Physical time [s] the progress line counts to: end_time, or with stop = max the stop rule's wait
    after the front reaches the bottom (t_bottom [s]) plus one swelling time."""
    if cfg.stop != "max" or not math.isfinite(t_bottom):
        return cfg.end_time
    return min(cfg.end_time, (1.0 + cfg.stop_hold) * (t_bottom + SWELL_TIME_S))


# the model front's arrival at the bottom is re-estimated every update from its current rate, then frozen once there
t_front_bottom = front.law.time_to_depth(H0) if cfg.liquid_mode == "power_law" else math.nan
t_expected = expected_end(t_front_bottom)


def wetted_box_porosity(pos, rad, in_tab):
    lo, hi = tablet_box(pos, rad, in_tab)
    sh = cfg.voxel_box_shrink_d50 * D50
    z_front = Z_TOP - front.depth
    cyl = tablet_cylinder(pos, rad, in_tab, lo, hi)
    return (
        tablet_voxel_porosity(lo + sh, hi - sh, cyl)[1],
        tablet_voxel_porosity((lo[0] + sh, lo[1] + sh, max(z_front, lo[2] + sh)), hi - sh, cyl)[1],
    )


def measure(pos, rad, pairs, fn, need_cells):
    """One row of the time series (and the cell arrays when the triangulation ran)."""
    global r_c, eps_wet
    frag = fragment_summary(len(ids), pairs, mat_index, len(MATERIAL_NAMES))
    in_tab = frag["in_largest"]
    lo, hi = tablet_box(pos, rad, in_tab)
    eps_tab = eps_wetv = math.nan
    if cfg.porosity_every and counters["update"] % cfg.porosity_every == 0 or cfg.wetted_porosity == "voxel":
        eps_tab, eps_wetv = wetted_box_porosity(pos, rad, in_tab)
    cells = None
    n_cells, mean_pore, eps_cells = 0, math.nan, math.nan
    if need_cells:
        c, cr, cp, cv = pore_cells(pos, rad, in_tab)
        cells = (c, cr, cp, cv)
        n_cells = int(c.shape[0])
        keep = cr < rules.max_pore_radius
        mean_pore = float(cr[keep].mean()) if np.any(keep) else math.nan
        r_c = pore_state.update(c[:, 2], cr, Z_TOP, front.depth)
        eps_cells = wetted_porosity(c[:, 2], cp, cr, Z_TOP, front.depth, EPS0, rules)
    if cfg.liquid_mode == "model":
        if cfg.wetted_porosity == "voxel":
            eps_wet = EPS0 if front.depth <= rules.initial_porosity_depth or not math.isfinite(eps_wetv) else eps_wetv
        else:
            eps_wet = eps_cells
        if not math.isfinite(r_c):
            keep = cells[1] < rules.max_pore_radius
            r_c = pore_state.r_c = float(cells[1][keep].mean())
    # face heights: the start height plus the mean displacement of the probes still attached (analysis.probes)
    # (a probe that has left the tablet stays out: analysis.probes.still_attached)
    fz = Z_FRONT0 + probe_displacement(pos, probes_front, PROBE_Z0_FRONT, still_attached(probes_front, in_tab, PROBE_LOST_FRONT))
    bz = Z_BACK0 + probe_displacement(pos, probes_back, PROBE_Z0_BACK, still_attached(probes_back, in_tab, PROBE_LOST_BACK))
    swelling_m = fz - Z_FRONT0 if math.isfinite(fz) else math.nan
    fmag = np.linalg.norm(fn, axis=1) if len(fn) else np.zeros(1)
    row = {
        "update": counters["update"],
        "time_s": front.time,
        "front_depth_m": front.depth,
        "z_front_m": Z_TOP - front.depth,
        "r_c_m": r_c,
        "capillary_pressure_Pa": front.pc,
        "permeability_m2": front.permeability,
        "eps_wetted": eps_wet if cfg.liquid_mode == "model" else math.nan,
        "eps_wetted_cells": eps_cells,
        "porosity_voxel_tablet": eps_tab,
        "porosity_voxel_wetted": eps_wetv,
        "n_cells": n_cells,
        "mean_pore_radius_m": mean_pore,
        "tablet_height_m": float(hi[2] - lo[2]),
        "tablet_radius_m": float(np.max(np.hypot(pos[in_tab, 0], pos[in_tab, 1]) + rad[in_tab])),
        "front_probe_z_m": fz,
        "back_probe_z_m": bz,
        "swelling_m": swelling_m,
        "thickness_swelling_m": (fz - bz) - (Z_FRONT0 - Z_BACK0) if math.isfinite(fz) and math.isfinite(bz) else math.nan,
        "swelling_normalised": math.nan,
        "t_star": float(normalised_time(front.time, D_MAIN, H0)),
        "wetted_fraction": float(swell.wet.mean()),
        "released_fraction": frag["released_fraction"],
        "escaped_particles": counters.get("escaped", 0),
        **{f"released_fraction_{m}": v for m, v in zip(MATERIAL_NAMES, frag["released_fraction_by_material"])},
        "largest_fragment_fraction": frag["largest_fraction"],
        "fragments": frag["fragments"],
        "force_mean_N": float(fmag.mean()),
        "force_max_N": float(fmag.max()),
        "dem_steps": counters["dem_steps"],
        "relax_steps": counters["relax_steps_last"] if "relax_steps_last" in counters else 0,
        "relax_capped": counters.get("relax_capped", 0),
        "relax_floored": counters.get("relax_floored", 0),
        "unbalanced_force": float(utils.unbalancedForce()),
        "dem_dt_s": O.dt,
        "wall_s": counters["wall_before"] + time.time() - T_START,
    }
    return row, frag, cells


def check_speeds(vel):
    vmax = float(np.linalg.norm(vel, axis=1).max()) if len(vel) else 0.0
    if not math.isfinite(vmax):
        raise InvalidSimulation("NaN in particle velocities")
    if vmax > cfg.max_speed:
        raise InvalidSimulation(f"a particle moves at {vmax:.3g} m/s > max_speed = {cfg.max_speed} m/s (exploding packing)")


def check_valid(pos, rad, pairs):
    """Stop on NaN, exploding speeds or contact-bearing particles outside the domain.

    Released particles (no contact) that fly out of the domain - the real-time
    scheme launches some - are frozen where they are and counted as escaped.
    """
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rad))):
        raise InvalidSimulation("NaN in particle positions or radii")
    if cfg.scheme == "realtime":  # the quasi-static relaxation checks speeds before it stops the packing
        check_speeds(SPH.velocities())
    out = np.any((pos < DOMAIN_LO) | (pos > DOMAIN_HI), axis=1)
    if np.any(out):
        free = np.bincount(np.asarray(pairs, dtype=np.int64).ravel(), minlength=len(ids)) == 0
        if np.any(out & ~free):
            raise InvalidSimulation(f"{int((out & ~free).sum())} particle(s) in contact left the domain (domain_margin = {cfg.domain_margin} tablet sizes)")
        for k in np.flatnonzero(out):
            b = O.bodies[int(ids[k])]
            if b.state.blockedDOFs != "xyzXYZ":
                b.state.blockedDOFs = "xyzXYZ"
                b.state.vel = (0, 0, 0)
                b.state.angVel = (0, 0, 0)
                counters["escaped"] = counters.get("escaped", 0) + 1
                log(f"released particle {int(ids[k])} left the domain: frozen there ({counters['escaped']} so far)")


def write_snapshot(pos, rad, pairs, fn_body, frag, cells):
    k = len(snap_rows)
    data = dict(
        time_s=np.array(front.time),
        front_depth_m=np.array(front.depth),
        z_top_m=np.array(Z_TOP),
        position_m=pos,
        radius_m=rad,
        radius0_m=swell.r0,
        mass_kg=PHYS_MASS0 * (rad / swell.r0) ** 3,
        inertia_kg_m2=PHYS_INERTIA0 * ((rad / swell.r0) ** 5)[:, None],
        dem_mass_kg=SPH.masses(),
        dem_inertia_kg_m2=inertia_array(),
        material_index=mat_index,
        material_names=np.array(MATERIAL_NAMES),
        force_N=fn_body,
        swell_start_s=swell.swell_start,
        f_w=swell.f_w,
        in_largest_fragment=frag["in_largest"],
        contact_pair=pairs,
    )
    if cells is not None:
        data.update(cell_centre_m=cells[0], cell_radius_m=cells[1], cell_porosity=cells[2], cell_volume_m3=cells[3])
    name = f"snap_{k:04d}.npz"
    with atomic_path(OUT / "snapshots" / name, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **data)
    if cfg.vtk:
        (OUT / "vtk").mkdir(exist_ok=True)
        vtk = export.VTKExporter(str(OUT / "vtk" / f"particles_{k:04d}"))
        vtk.exportSpheres(ids=[int(i) for i in ids], what=dict(radius="b.shape.radius", velocity="b.state.vel", material="b.material.id"))
    snap_rows.append({"snapshot": k, "time_s": front.time, "front_depth_m": front.depth, "file": f"snapshots/{name}"})
    write_csv(OUT / "snapshots" / "index.csv", pd.DataFrame(snap_rows))


def body_forces():
    return vector_rows([O.forces.f(int(i)) for i in ids])


def finish_rows():
    df = pd.DataFrame(rows)
    if len(df):
        smax = np.nanmax(df["swelling_m"].to_numpy()) if np.any(np.isfinite(df["swelling_m"])) else math.nan
        df["swelling_normalised"] = df["swelling_m"] / smax if smax and math.isfinite(smax) and smax > 0 else math.nan
    return df


def checkpoint():
    meta = {
        "domain_lo": DOMAIN_LO, "domain_hi": DOMAIN_HI, "size0": size0,
        "z_top": Z_TOP, "h0": H0, "eps0": EPS0, "eps0_box": EPS0_BOX, "front_probe_z0": Z_FRONT0, "back_probe_z0": Z_BACK0,
        "front": front.state(), "r_c_frozen": pore_state.r_c, "r_c": r_c, "eps_wet": eps_wet,
        "stop_t": stop_rule.t, "stop_s": stop_rule.s,
        "counters": {**counters, "wall_before": counters["wall_before"] + time.time() - T_START},
        "snapshots": snap_rows,
        "git_commits": COMMITS,
        "scheme_revisions": REVISIONS,
        "parameters": cfg.as_dict(),
    }
    arrays = {"radius0_m": swell.r0, "mass0_kg": PHYS_MASS0, "inertia0_kg_m2": PHYS_INERTIA0, "probes_front": probes_front, "probes_back": probes_back,
              "probe_z0_front_m": PROBE_Z0_FRONT, "probe_z0_back_m": PROBE_Z0_BACK,
              "probe_lost_front": PROBE_LOST_FRONT, "probe_lost_back": PROBE_LOST_BACK, **swell.state()}
    write_checkpoint(OUT, save_state, arrays, meta, pd.DataFrame(rows))


def set_radii(new_r):
    """Apply radii; DEM mass x f^3 and all inertia components x f^5 (Eq. 5.10-5.12), or, with equal
    numerical masses, the inertia 0.4 m_num r^2 of the new radius."""
    f = new_r / SPH.radii()
    for k in np.flatnonzero(f != 1.0):
        st = SPH.states[k]
        SPH.shapes[k].radius = float(new_r[k])
        if EQUAL_MASS:
            st.inertia = (0.4 * M_NUM * float(new_r[k]) ** 2,) * 3
        else:
            st.mass = float(st.mass * f[k] ** 3)
            st.inertia = st.inertia * float(f[k] ** 5)
    force_collider()


def run_dem(n):
    """``O.run(n)``, waiting; its wall time is counted (``dem_wall_s``: the rest of an update is Python)."""
    t0 = time.time()
    O.run(int(n), True)
    counters["dem_wall_s"] = counters.get("dem_wall_s", 0.0) + time.time() - t0


def relax():
    """Quasi-static relaxation: run DEM until the residual force is below relax_tol times
    max(mean contact force, force floor) (macro.relaxation_converged), or the step cap."""
    n = 0
    floor = cfg.relax_force_floor * FORCE_REF_N
    while n < cfg.relax_max_steps:
        run_dem(cfg.relax_chunk)
        n += cfg.relax_chunk
        if n < cfg.relax_min_steps:
            continue
        ub = utils.unbalancedForce()
        if ub < cfg.relax_tol:
            break
        if floor > 0 and relaxation_converged(ub, SPH.mean_force(), cfg.relax_tol, floor):
            counters["relax_floored"] = counters.get("relax_floored", 0) + 1
            break
    else:
        counters["relax_capped"] = counters.get("relax_capped", 0) + 1
        log(f"WARNING: relaxation stopped at relax_max_steps = {cfg.relax_max_steps} with unbalanced force {utils.unbalancedForce():.3g} > relax_tol = {cfg.relax_tol} ({counters['relax_capped']} times so far)")
    check_speeds(SPH.velocities())
    # the relaxed packing is at rest: its fictitious kinetic energy is not carried into the next step
    # (local damping acts on forces only, so a particle pushed free would otherwise drift forever)
    SPH.stop()
    return n


def wet_new(pos, t_old):
    """Wet the dry particles the front has passed; their start is the exact crossing time (quasistatic) or now (realtime)."""
    depth = Z_TOP - pos[:, 2]
    crossed = (~swell.wet) & (depth <= front.depth)
    if cfg.scheme == "quasistatic":
        start = np.clip(front.crossing_time(np.maximum(depth, 0.0)), t_old, front.time)
    else:
        start = np.full(depth.size, front.time)
    return swell.wet_particles(crossed, start)


def snapshot_due(t):
    return t + 1e-12 >= counters["snap_next"]


def next_event_time():
    times = [cfg.end_time]
    if cfg.snapshot_interval > 0:
        times.append(counters["snap_next"])
    times += [s for s in cfg.snapshot_times if s > front.time + 1e-12]
    return min(t for t in times if t > front.time + 1e-12) if any(t > front.time + 1e-12 for t in times) else cfg.end_time


def bump_snapshot_clock(t):
    future = [s for s in cfg.snapshot_times if s > t + 1e-12]
    nxt = (math.floor(t / cfg.snapshot_interval + 1e-9) + 1) * cfg.snapshot_interval if cfg.snapshot_interval > 0 else math.inf
    counters["snap_next"] = min([nxt] + future)


def record_update(pos, rad, pairs, fn):
    global t_front_bottom, t_expected
    need_cells = cfg.liquid_mode == "model" or (cfg.cells_every and counters["update"] % cfg.cells_every == 0)
    snap = snapshot_due(front.time) or counters["update"] == 0
    row, frag, cells = measure(pos, rad, pairs, fn, need_cells or snap)
    rows.append(row)
    front_done = front.depth >= H0 or row["wetted_fraction"] >= 0.999
    measured = row["swelling_m" if cfg.stop_measure == "front_face" else "thickness_swelling_m"]
    stop = cfg.stop == "max" and stop_rule.update(front.time, measured if math.isfinite(measured) else 0.0, front_done)
    done = stop or front.time >= cfg.end_time - 1e-12
    if snap or done:
        write_snapshot(pos, rad, pairs, body_forces(), frag, cells)
        bump_snapshot_clock(front.time)
    if snap or done or counters["update"] % cfg.checkpoint_every == 0:  # rewriting it every update grows as rows^2
        write_csv(OUT / "timeseries.csv", finish_rows())
    if cfg.liquid_mode == "model":
        if not front_done:
            t_front_bottom = front.time + front.time_for_advance(max(H0 - front.depth, 0.0), r_c, eps_wet)
        else:  # there: the time it got there (or the last estimate, if that was earlier)
            t_front_bottom = front.time if not math.isfinite(t_front_bottom) else min(t_front_bottom, front.time)
        t_expected = expected_end(t_front_bottom)
    frac = min(0.99, front.time / t_expected) if t_expected > 0 else 0.0
    log(
        f"update {counters['update']:5d} t = {front.time:8.4f} s L = {front.depth * 1e6:7.1f} um wet {100 * row['wetted_fraction']:5.1f} % "
        f"swelling {row['swelling_m'] * 1e6:7.2f} um released {100 * row['released_fraction']:5.2f} % "
        + (f"relax {row['relax_steps']:5d} steps" if cfg.scheme == "quasistatic" else f"{row['relax_steps']} DEM steps"),
        1.0 if done else frac,
    )
    return ((STOP_WHAT + " maximum passed") if stop else "end_time reached") if done else None


# ----------------------------------------------------------------------------- main loop
stop_reason = None
try:
    if not rows:  # t = 0
        counters["relax_steps_last"] = 0
        run_dem(1)
        counters["dem_steps"] += 1
        pos, rad, pairs, points, fn = geometry()
        check_valid(pos, rad, pairs)
        stop_reason = record_update(pos, rad, pairs, fn)
        checkpoint()
    # force scale of the relaxation floor: the mean contact force of the compact at t = 0 (kept in the time series)
    FORCE_REF_N = float(rows[0]["force_mean_N"])
    if cfg.scheme == "quasistatic" and cfg.relax_force_floor > 0:
        log(f"relaxation: unbalanced force < {cfg.relax_tol:g}, or mean residual force < {cfg.relax_tol:g} x {cfg.relax_force_floor:g} x {FORCE_REF_N:.3g} N (force floor)")
    while stop_reason is None:
        counters["update"] += 1
        t_old = front.time
        if cfg.fw_policy == "each_update" and counters["update"] > 1:
            pos, rad, pairs, points, fn = geometry(with_points=True)
            fw = available_surface_fraction(pos, rad, pairs, points, thesis_rules=cfg.fw_thesis_rules)
            swell.f_w = np.where(swell.wet, fw, swell.f_w)
        if cfg.scheme == "quasistatic":
            pos = SPH.positions()
            dt = choose_interval(
                front, swell, Z_TOP - pos[:, 2], radius_step=RADIUS_STEP, front_step=cfg.front_step_d50 * D50,
                dt_max=cfg.dt_max, dt_min=cfg.dt_min, pore=(r_c, eps_wet), until=next_event_time(),
            )
            front.advance(dt, r_c, eps_wet)
            wet_new(pos, t_old)
            swell.advance(t_old, front.time)
            set_radii(swell.radii())
            update_time_step()
            n = relax()
        else:
            n = cfg.update_steps
            run_dem(n)
            front.advance(n * O.dt, r_c, eps_wet)
            pos = SPH.positions()
            swell.advance(t_old, front.time)  # particles wetted earlier grow from their start
            wet_new(pos, t_old)  # newly wetted ones start now (thesis)
            set_radii(swell.radii())
        counters["dem_steps"] += n
        counters["relax_steps_last"] = n
        pos, rad, pairs, points, fn = geometry()
        check_valid(pos, rad, pairs)
        stop_reason = record_update(pos, rad, pairs, fn)
        if stop_reason or counters["update"] % cfg.checkpoint_every == 0:
            checkpoint()
except InvalidSimulation as exc:
    log(f"FAILED: {exc} at t = {front.time:.4g} s; last good checkpoint kept in {OUT / 'checkpoint'}")
    sys.exit(3)
except Exception as exc:
    log(f"FAILED: {type(exc).__name__}: {exc}")
    raise

# ----------------------------------------------------------------------------- results
df = finish_rows()
write_csv(OUT / "timeseries.csv", df)
t = df["time_s"].to_numpy()
s = df["swelling_m"].fillna(0.0).to_numpy()
from analysis.curves import time_of_max  # noqa: E402

t_max = time_of_max(t, s, cfg.stop_rel_tol) if len(t) else math.nan
h = df["thickness_swelling_m"].to_numpy(dtype=float)
h_ok = np.isfinite(h)
t_max_h = time_of_max(t[h_ok], h[h_ok], cfg.stop_rel_tol) if h_ok.sum() >= 2 else math.nan
rel = df["released_fraction"].to_numpy()
t50 = float(t[np.argmax(rel >= 0.5)]) if np.any(rel >= 0.5) else None
wall = counters["wall_before"] + time.time() - T_START
dem_counted = wall - counters.get("dem_wall_uncounted_s", 0.0)  # the wall time over which DEM time was counted
results = {
    "threads": O.numThreads,
    "git_commits_all_segments": COMMITS,
    "scheme_revision": SCHEME_REVISION[cfg.scheme],
    "scheme_revisions_all_segments": sorted(set(REVISIONS)),
    "eps0": EPS0,
    "eps0_box": EPS0_BOX,  # in the thesis's box, corners outside the tablet included (porosity_box)
    "h0_m": H0,
    "t_max_s": t_max,
    "t_star_max": float(normalised_time(t_max, D_MAIN, H0)),
    "swelling_max_m": float(np.nanmax(s)) if len(s) else math.nan,
    "stop_measure": cfg.stop_measure,  # which of the two maxima the stop rule waited for
    "t_max_thickness_s": t_max_h,
    "t_star_max_thickness": float(normalised_time(t_max_h, D_MAIN, H0)),
    "thickness_swelling_max_m": float(np.nanmax(h)) if h_ok.any() else math.nan,
    "released_fraction_final": float(rel[-1]),
    "time_to_50pct_released_s": t50,
    "stop_reason": stop_reason,
    "updates": counters["update"],
    "particles": {m: int((mat_index == k).sum()) for k, m in enumerate(MATERIAL_NAMES)},
    "dt_s": O.dt,
    "dt_start_s": DT_START,
    "dem_mass_kg_min": M_NUM,
    "stop_min_hold_s": STOP_MIN_HOLD,
    "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,  # of this segment's YADE process (Linux: kB)
    "relaxations_capped": counters.get("relax_capped", 0),
    "relaxations_floored": counters.get("relax_floored", 0),  # ended by the force floor (macro.relaxation_converged)
    "dem_wall_s": counters.get("dem_wall_s", 0.0),  # wall_s - dem_wall_s is the driver's Python work
    "dem_wall_covers_s": dem_counted,
    "diffusivity_for_t_star_m2_s": D_MAIN,
    "z": cfg.z,
}
man = manifest(
    "disintegration",
    cfg.as_dict(),
    seeds={"compaction": comp_man.get("seeds")},
    dem_steps=counters["dem_steps"],
    wall_s=wall,
    commit=START_COMMIT,
    extra={"yade_version": yade.config.version, "results": results, "material_names": MATERIAL_NAMES, "compaction": {"path": cfg.state, "formulation": cfg.formulation, "dem_params": DEM_PARAMS, "luding": comp_man["parameters"].get("luding")}},
)
write_json(OUT / "manifest.json", man)
(OUT / "manifest.previous.json").unlink(missing_ok=True)  # an extension's earlier manifest: this one supersedes it
if not cfg.keep_checkpoint:
    shutil.rmtree(OUT / "checkpoint", ignore_errors=True)
log(
    f"done ({stop_reason}): t_max = {t_max:.3g} s, T*_max = {results['t_star_max']:.4g} (thickness: {t_max_h:.3g} s, {results['t_star_max_thickness']:.4g}), released {100 * results['released_fraction_final']:.1f} %, "
    f"{counters['dem_steps']} DEM steps, {wall:.1f} s wall ({100 * counters.get('dem_wall_s', 0.0) / max(dem_counted, 1e-9):.0f} % of "
    + (f"the {dem_counted:.0f} s where DEM time was counted" if dem_counted < wall else "it") + " in DEM)",
    1.0,
)
log.close()
