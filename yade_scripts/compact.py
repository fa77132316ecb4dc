"""Double-punch compaction of a DEM tablet with the Luding law (thesis section 5.2.3, Appendix A.2).

Run ``yade -n -x yade_scripts/compact.py`` (default formulation) or through
``yade-batch params/batch/compaction_thesis.table yade_scripts/compact.py``.
Parameters come from ``readParamsFromTable`` (see ``compaction/config.py`` for
all of them and their defaults) and are validated before the scene is built.

Process: loose fill (built directly) -> both punches approach, then load at
``load_speed`` until the target pressure (``pressure_convention``) -> unload at
``unload_speed`` until the lower punch carries no force -> lift the upper punch
clear -> eject (the die is removed, the tablet rests on the lower punch) ->
relax (damping ``relax_damping``) until the unbalanced force is below
``relax_tol`` and the kinetic energy below ``relax_ke_fraction`` of its peak.  Particle-wall
contacts of the Luding law are linear elastic with stiffness ``kp`` (YADE sets
the plastic limits from the two sphere radii, zero for a wall), as in the
thesis's runs.

Outputs in ``out``: ``state.xml`` (real densities restored), ``snapshot.npz``,
``compaction.csv``, ``manifest.json``, ``log.txt``.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.realpath(sys.argv[0]))))

import atexit  # noqa: E402
import math  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yade.config  # noqa: E402
from yade import O, geom, utils  # noqa: E402
from yade.wrapper import (  # noqa: E402
    Bo1_Facet_Aabb,
    Bo1_Sphere_Aabb,
    Bo1_Wall_Aabb,
    ForceResetter,
    Ig2_Facet_Sphere_ScGeom,
    Ig2_Sphere_Sphere_ScGeom,
    Ig2_Wall_Sphere_ScGeom,
    InsertionSortCollider,
    InteractionLoop,
    Ip2_LudingMat_LudingMat_LudingPhys,
    Law2_ScGeom_LudingPhys_Basic,
    LudingMat,
    NewtonIntegrator,
    PyRunner,
)

import compaction  # noqa: E402
import params  # noqa: E402
from compaction.config import (  # noqa: E402
    DEFAULTS,
    RESUME_MAY_CHANGE,
    predicted_inertial_number,
    resume_conflicts,
    run_counts,
    validate,
)
from params import ParameterError  # noqa: E402
from params.batch_table import TableError, check_job_table, explain_reader_failure  # noqa: E402
from runfolder.checkpoint import latest_checkpoint, read_checkpoint, write_checkpoint  # noqa: E402
from runfolder.files import write_csv, write_text  # noqa: E402
from runfolder.lock import RunFolderError, take_folder  # noqa: E402
from runfolder.manifest import git_commit, manifest, publish_manifest  # noqa: E402
from runfolder.progress import ProgressLog  # noqa: E402
from yade_scripts.bridge import (
    Spheres,
    check_threads,
    contact_arrays,
    save_state,
    sphere_arrays,
    sphere_ids,
    tablet_porosity,
    write_snapshot,
)  # noqa: E402

try:  # the job's table line, as literals of declared parameters, before YADE's reader evals it
    check_job_table(os.environ.get("YADE_BATCH"), DEFAULTS)
except TableError as exc:
    print(f"ERROR: compaction parameters: {exc}", file=sys.stderr)
    sys.exit(2)
try:
    utils.readParamsFromTable(noTableOk=True, **DEFAULTS)
except Exception as exc:  # YADE's reader: unknown column, short row, a value eval cannot read (params.batch_table)
    print(
        f"ERROR: compaction parameters: {explain_reader_failure(os.environ.get('YADE_BATCH'), DEFAULTS, exc)}",
        file=sys.stderr,
    )
    sys.exit(2)
from yade.params import table  # noqa: E402

raw = {k: getattr(table, k) for k in DEFAULTS}
if not raw["out"] and os.environ.get("YADE_BATCH"):
    raw["out"] = f"runs/compact_{O.tags['description'] or O.tags['d.id']}"  # one folder per yade-batch job
try:
    cfg = validate(raw, source=os.environ.get("YADE_BATCH") or "readParamsFromTable defaults")
except ParameterError as exc:  # before anything is built or written
    print(f"ERROR: {exc}", file=sys.stderr)
    sys.exit(2)

OUT = Path(cfg.out)
if cfg.resume and cfg.overwrite:
    print("ERROR: compaction parameters: overwrite = 1 with resume = 1; allowed: one of them", file=sys.stderr)
    sys.exit(2)
if cfg.resume and (OUT / "manifest.json").exists():
    print(f"{OUT}: run already complete (manifest.json present); nothing to do")
    sys.exit(0)
try:  # one live process per run folder, a finished run never overwritten unasked (runfolder.lock)
    LOCK, CLAIM_NOTES = take_folder(OUT, overwrite=cfg.overwrite)
except RunFolderError as exc:
    print(f"ERROR: compaction parameters: out = {cfg.out!r}: {exc}", file=sys.stderr)
    sys.exit(2)
atexit.register(LOCK.release)
log = ProgressLog(OUT / "log.txt")
for note in CLAIM_NOTES:
    log(note)
T_START = time.time()
START_COMMIT = git_commit()  # the code this process runs (HEAD may move before it ends)
RESUME_FROM, RESUMED = None, None
if cfg.resume:
    RESUME_FROM = latest_checkpoint(
        OUT, report=lambda path, problem: log(f"WARNING: {path.name} failed its checks ({problem}): not resumed from")
    )
    if RESUME_FROM is None:
        log("resume=1 but no complete checkpoint in the run folder: starting from the loose fill")
    else:
        _, RESUMED, RESUMED_ROWS = read_checkpoint(RESUME_FROM)
        bad = resume_conflicts(RESUMED["parameters"], cfg.as_dict())
        if bad:
            msg = "; ".join(f"{k} = {b!r} (the run has {a!r})" for k, a, b in bad)
            print(
                f"ERROR: compaction parameters ({cfg.out}): resuming {RESUME_FROM} with {msg}; "
                f"allowed to change on resume: {', '.join(sorted(RESUME_MAY_CHANGE))}",
                file=sys.stderr,
            )
            sys.exit(2)
form = params.load_formulation(cfg.formulation)
FORMULATION_FILE = params.active_formulation_file()  # a user's file (formulation_file), validated with the rest
if FORMULATION_FILE is not None:
    write_text(OUT / "formulation.toml", FORMULATION_FILE.path.read_text())  # the file as this run read it
    for w in FORMULATION_FILE.warnings:
        log(f"WARNING: {w}")
mats = params.load_materials()
dem = params.load_dem()
MATERIAL_NAMES = list(form.components)
thesis = cfg.schedule == "thesis"

# ----------------------------------------------------------------------------- particles
rng = np.random.default_rng(cfg.seed)
counts, mean_r = run_counts(cfg.formulation, cfg.scale, cfg.n_particles)
radii, mat_index = [], []
for k, m in enumerate(MATERIAL_NAMES):
    if cfg.psd == "thesis":
        r = compaction.thesis_radii(counts[m], mean_r[m], dem.psd[m].r_rel_fuzz, rng)
    else:
        dist = compaction.fit_lognormal(mats[m].d10, mats[m].d50, mats[m].d90)
        r = compaction.measured_radii(counts[m], dist, rng)
    radii.append(r)
    mat_index.append(np.full(r.size, k))
radii = np.concatenate(radii)
mat_index = np.concatenate(mat_index)
segments = int(dem.die.facet_segments)
apothem = cfg.die_radius * math.cos(math.pi / segments)  # the facet die is a polygon inscribed in the circle
centres, fill_h = compaction.random_loose_fill(radii, 0.999 * apothem, cfg.fill_solid_fraction, z0=0.0, rng=rng)
solid_volume = float(np.sum(4.0 / 3.0 * np.pi * radii**3))
AREA = math.pi * cfg.die_radius**2


# ----------------------------------------------------------------------------- scene
def luding(material, density, label):
    """A Luding material with ``material``'s contact parameters of the run's set (``cfg.luding``;
    all of k1, kp, kc, ks set: an unset ks gives NaN forces)."""
    c = cfg.luding[material]
    return LudingMat(
        k1=c["k1"],
        kp=c["kp"],
        kc=c["kc"],
        ks=c["ks"],
        PhiF=c["phi_f"],
        G0=c["g0"],
        frictionAngle=mats[material].friction_angle,
        density=density,
        label=label,
    )


main = form.main_material
true_rho = np.array([mats[m].true_density for m in MATERIAL_NAMES])
sphere_mass = 4.0 / 3.0 * np.pi * radii**3 * true_rho[mat_index]
# density scale per material: with equal_time_scales, a material of smaller spheres is made as heavy
# (smallest sphere against smallest sphere) as the main one, so it does not shorten the time step
m_floor = sphere_mass[mat_index == MATERIAL_NAMES.index(main)].min()
rho_scale = np.array(
    [
        cfg.density_scale * (max(1.0, m_floor / sphere_mass[mat_index == k].min()) if cfg.equal_time_scales else 1.0)
        for k in range(len(MATERIAL_NAMES))
    ]
)
mat_ids = [O.materials.append(luding(m, mats[m].true_density * rho_scale[k], m)) for k, m in enumerate(MATERIAL_NAMES)]
wall_mat = O.materials.append(luding(main, mats[main].true_density, "tooling"))
for c, r, k in zip(centres, radii, mat_index):
    O.bodies.append(utils.sphere(tuple(c), float(r), material=mat_ids[int(k)]))
die_height = dem.die.height
die_ids = O.bodies.append(
    geom.facetCylinder(
        (0, 0, die_height / 2 - 0.5 * cfg.die_radius),
        cfg.die_radius,
        die_height,
        segmentsNumber=segments,
        wallMask=4,
        material=wall_mat,
    )
)
gap = 0.0 if not thesis else 1e-4
lower_id = O.bodies.append(
    utils.wall((0, 0, float((centres[:, 2] - radii).min()) - gap), axis=2, sense=1, material=wall_mat)
)
upper_id = O.bodies.append(
    utils.wall((0, 0, float((centres[:, 2] + radii).max()) + gap), axis=2, sense=-1, material=wall_mat)
)
if thesis:
    # the thesis places the punches only after settling; park the upper one far above
    O.bodies[upper_id].state.pos = (0, 0, die_height)

m_min = float(np.min(sphere_mass * rho_scale[mat_index]))
KP_MAX = max(c["kp"] for c in cfg.luding.values())  # the stiffest branch of any contact sets the stable step
dt_crit = compaction.critical_timestep(m_min, KP_MAX)
O.dt = cfg.dt if cfg.dt is not None else cfg.dt_safety * dt_crit
if O.dt > 0.5 * dt_crit:
    log(f"WARNING: dt = {O.dt:.3g} s exceeds 0.5 sqrt(m_min/kp) = {0.5 * dt_crit:.3g} s")

fac = dem.contact_detection
O.engines = [
    ForceResetter(),
    InsertionSortCollider(
        [Bo1_Sphere_Aabb(aabbEnlargeFactor=fac.aabb_enlarge_factor), Bo1_Facet_Aabb(), Bo1_Wall_Aabb()]
    ),
    InteractionLoop(
        [
            Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=fac.interaction_detection_factor),
            Ig2_Facet_Sphere_ScGeom(),
            Ig2_Wall_Sphere_ScGeom(),
        ],
        [Ip2_LudingMat_LudingMat_LudingPhys()],
        [Law2_ScGeom_LudingPhys_Basic()],
    ),
    # gravity divided by the density scale: particles keep their real weight (the scaling slows the dynamics only)
    NewtonIntegrator(damping=cfg.damping, gravity=(0, 0, -9.81 / cfg.density_scale), label="newton"),
    PyRunner(command="controller()", iterPeriod=cfg.check_every, label="ctrl"),
]
if RESUMED is not None:  # the scene as checkpointed (same bodies and ids: the fill above is rebuilt from the seed)
    O.load(str(RESUME_FROM / "state.yade.gz"))
ids = sphere_ids()
SPH = Spheres(ids)
d50_main = params.main_d50(form)
d_mean = float(np.mean(2 * radii))
rho_dyn = float(np.mean(true_rho[mat_index] * rho_scale[mat_index]))
F_TARGET = compaction.target_punch_force(cfg.pressure, AREA, cfg.pressure_convention)

log(
    f"compaction {cfg.formulation}: {dict(counts)} spheres, schedule {cfg.schedule}, "
    f"target {cfg.pressure / 1e6:.1f} MPa "
    f"({cfg.pressure_convention} convention, {F_TARGET:.3g} N per punch), die R = {cfg.die_radius * 1e3:.3f} mm"
)
check_threads(cfg.threads, log)
log(
    f"Luding parameters ({cfg.dem_params}): "
    + "; ".join(
        f"{m} k1 {c['k1']:.4g}, kp {c['kp']:.4g}, kc {c['kc']:.4g} N/m, PhiF {c['phi_f']:.4g}"
        for m, c in cfg.luding.items()
    )
)
log(
    f"dt = {O.dt:.3g} s = {O.dt / dt_crit:.3f} sqrt(m_min/kp) (m_min {m_min:.3g} kg incl. density scale "
    + ", ".join(f"{m} {rho_scale[k]:.4g}" for k, m in enumerate(MATERIAL_NAMES))
    + ")"
)
log(
    f"load speed {cfg.load_speed:.4g} m/s per punch, unload {cfg.unload_speed:.4g} m/s; "
    "predicted inertial number while loading "
    f"{predicted_inertial_number(cfg):.3g} (solid height {cfg.solid_height * 1e3:.3f} mm; "
    f"limit {cfg.max_inertial_number})"
)


# ----------------------------------------------------------------------------- measurements
def punch_forces():
    """Axial forces on the upper and lower punch [N] (0 for a punch already removed)."""
    fu = abs(O.forces.f(upper_id)[2]) if O.bodies[upper_id] is not None else 0.0
    return fu, abs(O.forces.f(lower_id)[2])


def tablet_box():
    pos, rad, _, _ = sphere_arrays(ids)
    return (pos - rad[:, None]).min(axis=0), (pos + rad[:, None]).max(axis=0)


def tablet_top():
    """Top of the tablet [m] for the punch clearance: of every sphere (``unload_clearance = "all"``), or of those
    not touching the upper punch (``"tablet"``): a few spheres stuck to the retreating punch by adhesion used to
    hold the unloading for thousands of steps (3,100 of 9,700 at thesis scale) while they were dragged up."""
    pos, rad = SPH.positions(), SPH.radii()
    top = pos[:, 2] + rad
    if cfg.unload_clearance == "tablet" and O.bodies[upper_id] is not None:
        stuck = [i.id1 if i.id2 == upper_id else i.id2 for i in O.interactions.withBody(upper_id) if i.isReal]
        keep = ~np.isin(SPH.ids, np.asarray(stuck, dtype=np.int64))
        if keep.any():
            return float(top[keep].max())
    return float(top.max())


def voxel_porosity(resolution):
    """``voxelPorosity`` in the tablet's box shrunk by box_shrink_d50 * D50 on each side (thesis)."""
    lo, hi = tablet_box()
    shrink = cfg.voxel_box_shrink_d50 * d50_main
    start, end = lo + shrink, hi - shrink
    if resolution <= 0 or np.any(end <= start):
        return math.nan
    return float(utils.voxelPorosity(int(resolution), tuple(start), tuple(end)))


rows = []
state = {"phase": "settle" if thesis else "approach", "steps": {}, "max_I_loading": 0.0, "p_peak": 0.0}
WALL = {"before": 0.0, "checkpoint": time.time(), "segments": [START_COMMIT]}
if RESUMED is not None:
    state = RESUMED["state"]
    rows = RESUMED_ROWS.to_dict("records")
    WALL["before"] = float(RESUMED["wall_s"])
    WALL["segments"] = list(RESUMED.get("git_commits", [])) + [START_COMMIT]
    log(
        f"resumed from {RESUME_FROM} at step {O.iter} (phase {state['phase']}, "
        f"{WALL['before']:.0f} s of wall time before)"
    )


def newton_engine():
    """The scene's NewtonIntegrator (the label ``newton`` would name the pre-resume one)."""
    return next(e for e in O.engines if isinstance(e, NewtonIntegrator))


def checkpoint():
    """Save the scene and the controller's state (runfolder.checkpoint: verified, the previous one kept)."""
    meta = {
        "state": state,
        "parameters": cfg.as_dict(),
        "wall_s": WALL["before"] + time.time() - T_START,
        "iteration": O.iter,
        "git_commits": WALL["segments"],
    }
    write_checkpoint(OUT, save_state, {}, meta, pd.DataFrame(rows))
    WALL["checkpoint"] = time.time()


def record():
    if rows and rows[-1]["iteration"] == O.iter and rows[-1]["phase"] == state["phase"]:
        return rows[-1]
    fu, fl = punch_forces()
    upper = O.bodies[upper_id]
    zu, vu = (upper.state.pos[2], upper.state.vel[2]) if upper is not None else (math.nan, 0.0)
    zl, vl = O.bodies[lower_id].state.pos[2], O.bodies[lower_id].state.vel[2]
    h = zu - zl
    p_mean = 0.5 * (fu + fl) / AREA
    i_num = (
        compaction.inertial_number((vl - vu) / h if h > 0 else 0.0, d_mean, rho_dyn, p_mean) if p_mean > 0 else math.nan
    )
    if state["phase"] == "load" and p_mean > 0.05 * cfg.pressure and math.isfinite(i_num):
        state["max_I_loading"] = max(state["max_I_loading"], i_num)
    rows.append(
        {
            "time_s": O.time,
            "iteration": O.iter,
            "phase": state["phase"],
            "z_upper_m": zu,
            "z_lower_m": zl,
            "force_upper_N": fu,
            "force_lower_N": fl,
            "pressure_upper_Pa": fu / AREA,
            "pressure_lower_Pa": fl / AREA,
            "pressure_reported_Pa": compaction.reported_pressure(fu, fl, AREA, cfg.pressure_convention),
            "porosity_cylinder": compaction.cylinder_porosity(solid_volume, cfg.die_radius, h)
            if math.isfinite(h) and state["phase"] != "settle"
            else math.nan,
            "porosity_voxel": voxel_porosity(cfg.curve_voxel_resolution) if fu + fl > 0 else math.nan,
            "inertial_number": i_num,
            "unbalanced_force": utils.unbalancedForce(),
        }
    )
    return rows[-1]


def overlap_ratio():
    """Mean overlap over reduced radius of the sphere-sphere contacts now
    (:func:`compaction.mean_overlap_over_radius`)."""
    pairs, _, _, _, overlap = contact_arrays(ids)
    return compaction.mean_overlap_over_radius(pairs, overlap, sphere_arrays(ids)[1])


def set_punch_speeds(v_upper, v_lower):
    if O.bodies[upper_id] is not None:
        O.bodies[upper_id].state.vel = (0, 0, v_upper)
    O.bodies[lower_id].state.vel = (0, 0, v_lower)


def enter(phase):
    state["steps"][state["phase"]] = O.iter - state.get("iter_phase", 0)
    state["iter_phase"] = O.iter
    state["phase"] = phase
    log(f"-> {phase} at step {O.iter}")


def fraction_done(fu, fl):
    """Rough overall progress for the log: phases weighted, loading by the force reached."""
    # the thesis schedule spends about 3/4 of its steps settling under gravity (measured: 4e6 of 5.5e6)
    settle_w = 0.75 if cfg.settling_steps else 0.0
    base = {
        "settle": 0.0,
        "approach": settle_w,
        "load": settle_w + 0.05,
        "unload": 0.85,
        "eject": 0.93,
        "relax": 0.95,
        "done": 1.0,
    }
    ph = state["phase"]
    if ph == "load":
        return base["load"] + (0.8 - settle_w) * min(1.0, min(fu, fl) / F_TARGET)
    if ph == "settle" and cfg.settling_steps:
        return settle_w * min(1.0, O.iter / cfg.settling_steps)
    if ph == "relax" and cfg.relax_max_steps:  # at most relax_max_steps: the ETA is an upper bound
        return base["relax"] + 0.05 * min(1.0, (O.iter - state["iter_phase"]) / cfg.relax_max_steps)
    return base.get(ph, 0.0)


def finish():
    enter("done")
    set_punch_speeds(0, 0)
    record()
    tab = tablet_porosity(ids, d50_main, cfg.voxel_box_shrink_d50, cfg.voxel_resolution)
    eps_voxel, eps_in, eps_cyl, r_tab, h_tab = (
        tab["porosity_voxel"],
        tab["porosity_in_cylinder"],
        tab["porosity_cylinder"],
        tab["tablet_radius_m"],
        tab["tablet_height_m"],
    )
    if tab["detached_spheres"]:
        log(
            f"{tab['detached_spheres']} sphere(s) knocked off the tablet (not in its largest contact group): "
            "left out of its porosity and size"
        )
    # restore real masses before saving (density scaling was for the pressing only)
    for i, k in zip(ids, mat_index):  # sphere ids are in creation order, as radii and mat_index
        b = O.bodies[int(i)]
        b.state.mass /= rho_scale[k]
        b.state.inertia = b.state.inertia / rho_scale[k]
    for k, mid in enumerate(mat_ids):
        O.materials[mid].density = mats[MATERIAL_NAMES[k]].true_density
    state_path = OUT / f"state{cfg.state_format}"
    save_state(state_path)
    write_snapshot(
        OUT / "snapshot.npz", MATERIAL_NAMES, extra={"material_index_of_body": mat_index, "lower_punch_id": lower_id}
    )
    write_csv(OUT / "compaction.csv", pd.DataFrame(rows))
    wall = WALL["before"] + time.time() - T_START  # all segments of a resumed run
    results = {
        "porosity_voxel_final": eps_voxel,
        "porosity_in_cylinder_final": eps_in,
        "box_outside_fraction": tab["box_outside_fraction"],
        "porosity_cylinder_final": eps_cyl,
        "porosity_voxel_in_die": state.get("porosity_voxel_in_die"),
        "relax_settled": state.get("relax_settled"),
        "relax_settled_by": state.get(
            "relax_settled_by"
        ),  # "total": all motion died out; "bulk": all but a rigid drift and rattlers
        "tablet_height_m": h_tab,
        "detached_spheres": tab["detached_spheres"],
        "tablet_radius_m": r_tab,
        "peak_pressure_reported_Pa": state["p_peak"],
        "mean_overlap_over_radius_peak": state.get("overlap_peak"),
        "mean_overlap_over_radius_final": overlap_ratio(),
        "max_inertial_number_loading": state["max_I_loading"],
        "lower_punch_force_at_stop_N": state.get("lower_force_at_stop"),
        "particles": {m: int(counts[m]) for m in MATERIAL_NAMES},
        "solid_volume_m3": solid_volume,
        "fill_height_m": fill_h,
        "dt_s": O.dt,
        "density_scale_per_material": {m: float(rho_scale[k]) for k, m in enumerate(MATERIAL_NAMES)},
        "threads": O.numThreads,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,  # of this YADE process (Linux: kB)
        "dt_over_sqrt_m_min_over_kp": O.dt / dt_crit,
        "steps_per_phase": state["steps"],
        "lower_punch_id": lower_id,
        "state_file": state_path.name,
        "resumed": RESUMED is not None,
        "git_commits_all_segments": WALL["segments"],
    }
    man = manifest(
        "compaction",
        cfg.as_dict(),
        seeds={"numpy": cfg.seed},
        dem_steps=O.iter,
        wall_s=wall,
        commit=START_COMMIT,
        extra={
            "yade_version": yade.config.version,
            "results": results,
            "material_names": MATERIAL_NAMES,
            **(
                {
                    "formulation_file": {
                        "path": str(FORMULATION_FILE.path),
                        "sha256": dict(FORMULATION_FILE.files),
                        "warnings": list(FORMULATION_FILE.warnings),
                    }
                }
                if FORMULATION_FILE is not None
                else {}
            ),
        },
    )
    publish_manifest(OUT, man)  # last, naming the checksums of every output: the set is published at once
    for name in ("checkpoint", "checkpoint.previous"):  # a finished compaction is not resumed (nor extended)
        shutil.rmtree(OUT / name, ignore_errors=True)
    log(
        f"done: {O.iter} steps, {wall:.1f} s wall; porosity voxel {100 * eps_voxel:.2f} % "
        f"(inside the tablet {100 * eps_in:.2f} %), cylinder {100 * eps_cyl:.2f} %, "
        f"peak {state['p_peak'] / 1e6:.1f} MPa, max I while loading {state['max_I_loading']:.3g}",
        1.0,
    )
    log.close()
    O.pause()


def controller():
    if cfg.checkpoint_every_s and time.time() - WALL["checkpoint"] >= cfg.checkpoint_every_s:
        checkpoint()
    fu, fl = punch_forces()
    p_rep = compaction.reported_pressure(fu, fl, AREA, cfg.pressure_convention)
    state["p_peak"] = max(state["p_peak"], p_rep)
    ph = state["phase"]
    if O.iter % cfg.record_every == 0:
        rec = record()
        log(
            f"{ph:8s} step {O.iter:9d} P = {p_rep / 1e6:8.2f} MPa eps_cyl = {rec['porosity_cylinder']:.4f} "
            f"eps_vox = {rec['porosity_voxel']:.4f} "
            f"I = {rec['inertial_number']:.2e}",
            fraction_done(fu, fl),
        )
    if ph == "settle":
        if O.iter >= cfg.settling_steps and utils.unbalancedForce() <= 1.0:
            lo, hi = tablet_box()
            O.bodies[upper_id].state.pos = (0, 0, float(hi[2]) + 1e-4)
            O.bodies[lower_id].state.pos = (0, 0, float(lo[2]) - 1e-4)
            set_punch_speeds(-cfg.load_speed, cfg.load_speed)
            enter("load")
    elif ph == "approach":
        set_punch_speeds(-cfg.approach_speed, cfg.approach_speed)
        # fast approach through the loose fill until the bed is about to carry load
        h = O.bodies[upper_id].state.pos[2] - O.bodies[lower_id].state.pos[2]
        if solid_volume / (AREA * h) >= cfg.approach_solid_fraction:
            set_punch_speeds(-cfg.load_speed, cfg.load_speed)
            enter("load")
    elif ph == "load":
        # until the bed carries load, close a little faster (the dynamic pressure rho v^2 stays far below the threshold)
        v = (
            cfg.load_speed
            if min(fu, fl) / AREA >= cfg.touch_pressure_fraction * cfg.pressure
            else min(cfg.approach_speed, 2.5 * cfg.load_speed)
        )
        if fu < F_TARGET or fl < F_TARGET:
            set_punch_speeds(-v, v)
        if fu >= F_TARGET and fl >= F_TARGET:
            record()
            state["z_lower_peak"] = O.bodies[lower_id].state.pos[2]
            state["h_peak"] = O.bodies[upper_id].state.pos[2] - state["z_lower_peak"]
            state["overlap_peak"] = overlap_ratio()
            set_punch_speeds(cfg.unload_speed, -cfg.unload_speed)
            enter("unload")
    elif ph == "unload":
        # "no force" on the lower punch: below unload_force_fraction of the target; once free it stays
        # put (die-wall friction can lock part of the tablet's elastic recovery until ejection)
        if not state.get("lower_stopped"):
            free = fl <= cfg.unload_force_fraction * F_TARGET
            travelled = state["z_lower_peak"] - O.bodies[lower_id].state.pos[2]
            if not free and travelled > 0.2 * state["h_peak"]:
                log(
                    f"WARNING: lower punch still carries {fl:.3g} N after moving {travelled * 1e6:.0f} um down; "
                    "stopping it"
                )
                free = True
            if free:
                O.bodies[lower_id].state.vel = (0, 0, 0)
                state["lower_stopped"] = True
                state["lower_force_at_stop"] = fl
                record()
                log(f"lower punch free at step {O.iter} ({fl:.3g} N)")
        if state.get("lower_stopped") and fu <= cfg.unload_force_fraction * F_TARGET:
            # the upper punch no longer touches the tablet: lift it clear at the approach speed
            O.bodies[upper_id].state.vel = (0, 0, max(cfg.unload_speed, cfg.approach_speed))
        if state.get("lower_stopped") and O.bodies[upper_id].state.pos[2] > tablet_top() + 2e-4:
            set_punch_speeds(0, 0)
            # the thesis script saves here, in the die: keep that porosity too
            state["porosity_voxel_in_die"] = voxel_porosity(cfg.voxel_resolution)
            record()
            O.bodies.erase(upper_id)
            for i in die_ids:
                O.bodies.erase(i)
            enter("eject")
    elif ph == "eject":
        newton_engine().damping = cfg.relax_damping
        state["ke_peak"] = 0.0
        enter("relax")
    elif ph == "relax":
        # free tablet: converged when the forces balance and its motion (e.g. radial breathing) has died out.
        # Its motion is measured twice: all of it (as always), and that of its bulk (compaction.bulk_kinetic_energy):
        # without the centre-of-mass translation - a tablet that springs off the lower punch drifts as a rigid
        # body, which local damping does not slow (no net force) - and without the fastest 1 % of spheres, loose
        # surface spheres that roll on their neighbours undamped (relax_settled_by).
        ke = utils.kineticEnergy()
        ke_int = compaction.bulk_kinetic_energy(SPH.masses(), SPH.velocities())
        state["ke_peak"] = max(state["ke_peak"], ke)
        state["ke_int_peak"] = max(state.get("ke_int_peak", 0.0), ke_int)
        balanced = utils.unbalancedForce() < cfg.relax_tol
        by = (
            "total"
            if ke <= cfg.relax_ke_fraction * state["ke_peak"]
            else "bulk"
            if ke_int <= cfg.relax_ke_fraction * state["ke_int_peak"]
            else None
        )
        settled = balanced and by is not None
        if settled:
            state["relax_settled_by"] = by
        if settled or O.iter - state["iter_phase"] >= cfg.relax_max_steps:
            if not settled:
                log(f"WARNING: relaxation stopped at relax_max_steps = {cfg.relax_max_steps} before settling")
            state["relax_settled"] = bool(settled)
            finish()


record()
try:
    O.run(wait=True)
except Exception as exc:  # a PyRunner error stops the simulation: fail loudly, keep what was written
    log(f"FAILED: {exc}")
    sys.exit(1)
if state["phase"] != "done":
    log(f"FAILED: simulation stopped in phase {state['phase']}")
    sys.exit(1)
utils.waitIfBatch()
