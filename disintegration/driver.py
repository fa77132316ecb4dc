"""The disintegration loop (thesis 5.2.3, 6.2.2, Appendix A.2.1/A.2.2) against an
:class:`~disintegration.engine.Engine`.

A compact is reloaded by the adapter (``yade_scripts/disintegrate.py``), which hands the scene to
this loop as an engine.  The liquid enters through the top face; the reference surface is the
top particle centre plus the mean radius, fixed at t = 0 (as the appendix scripts).  A particle is
wetted when the front passes its centre and then swells by the exact solution of Eq. 5.4-5.5 with
``D_eff = f_w D``; mass and the three inertia components are scaled by ``f^3`` and ``f^5``
(Eq. 5.10-5.12).  Pore cells come from a triangulation of the particle centres
(``liquid/cells.py``); a domain ``domain_margin`` tablet sizes around the tablet bounds is where
particles may go.

Schemes (``scheme``): ``quasistatic`` macro steps with relaxation (default) or the thesis's
``realtime`` stepping; all parameters in ``disintegration/config.py``.  Outputs:
``docs/run_format.md``.

Use::

    run = DisintegrationRun(raw_parameters, source)     # validated (ParameterError)
    if not run.nothing_to_do:
        state = run.open()                               # run folder, log, checkpoint to resume
        engine = ...load state (fresh: strip non-spheres), build an Engine with run.damping...
        code = run.execute(engine)                       # 0 done, 3 invalid simulation
"""

from __future__ import annotations

import contextlib
import math
import os
import resource
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import QhullError

import params
from liquid.cells import pore_cells as triangulate
from liquid.front import FrontIntegrator, PowerLaw
from liquid.pores import FrontPoreState, PoreSampling, wetted_porosity
from measures.curves import normalised_time, swelling_maximum
from measures.fragments import first_time_below, fragment_summary
from measures.probes import probe_displacement, probe_height, select_probes, still_attached
from measures.voxels import box_outside_fraction, porosity_inside_cylinder
from params import ParameterError
from runfolder.checkpoint import latest_checkpoint, read_checkpoint, write_checkpoint
from runfolder.files import write_csv, write_npz
from runfolder.lock import RunFolderError, take_folder
from runfolder.manifest import git_commit, load_manifest, manifest, publish_manifest
from runfolder.progress import ProgressLog
from runfolder.vtk import write_collection, write_particles
from swelling.surface import available_surface_fraction

from .bonds import BondLedger, drag_force, holding_pairs, tensile_strength, wet_factor
from .config import RESUME_MAY_CHANGE, SCHEME_REVISION, resume_conflicts, validate, z_regression_warnings
from .engine import Engine
from .front_adapters import ModelFront, PowerLawFront
from .macro import (
    MEASURE_COLUMNS,
    MEASURE_NAMES,
    ParticleSwelling,
    StopRule,
    choose_interval,
    disintegration_end_s,
    expected_end_s,
    relaxation_converged,
    remaining_wall_s,
    stop_measure_series,
)
from .predictor import equilibrium_displacement

EXIT_DONE, EXIT_OTHER, EXIT_BAD_PARAMETERS, EXIT_INVALID = 0, 1, 2, 3
ETA_WINDOW = 10
"""Updates over which the progress line's wall time per update is averaged (:func:`macro.remaining_wall_s`)."""


class InvalidSimulation(RuntimeError):
    """The packing became invalid; the run stops and keeps its last good checkpoint."""


@dataclass
class Scene:
    """What the adapter loads before it builds the engine."""

    state_file: str
    """State to load: the compact's, or the checkpoint's to resume."""
    fresh: bool
    """A fresh start: the compact's punches and die (every body that is not a sphere) are removed."""


class DisintegrationRun:
    """One disintegration run folder: validated parameters, then :meth:`open`, then :meth:`execute`.

    Parameters
    ----------
    raw : dict
        Parameters as ``readParamsFromTable`` gives them (``disintegration/config.py``).
    source : str
        Where they came from, for error messages.

    Raises
    ------
    ParameterError
        Bad parameters, or a run folder that cannot take this run (before anything is written).
    """

    def __init__(self, raw: dict, source: str):
        self.cfg = cfg = validate(raw, source=source)
        self.out = Path(cfg.out)
        self.finished = (self.out / "manifest.json").exists()
        if cfg.overwrite and (cfg.resume or cfg.extend):
            raise ParameterError(
                f"overwrite = 1 with {'resume' if cfg.resume else 'extend'} = 1: allowed: one of them "
                "(overwrite starts a new run, resume and extend continue the one in out)"
            )
        if self.finished and cfg.overwrite:
            self.finished = False  # open() moves it aside, then this is a new run
        if self.finished and not (cfg.resume or cfg.extend):
            raise ParameterError(
                f"out = {cfg.out!r}: a finished run is already there; allowed: a new folder, "
                "resume=1 (which then does nothing), "
                "extend=1 (continue it from its kept checkpoint) "
                f"or overwrite=1 (moves it aside to {self.out.name}.replaced-<UTC time>)"
            )
        if self.finished and cfg.extend and latest_checkpoint(self.out) is None:
            raise ParameterError(
                f"extend = 1: {self.out} has no kept checkpoint "
                "(it finished with keep_checkpoint = 0 or before finished runs kept one); "
                "allowed: resume=1 on an unfinished run, or a new run"
            )

    @property
    def nothing_to_do(self) -> bool:
        """A finished run asked to resume (not to extend)."""
        return self.finished and not self.cfg.extend

    @property
    def damping(self) -> float:
        """Local damping of the DEM: the relaxation's (quasi-static) or the thesis's (real-time)."""
        return self.cfg.relax_damping if self.cfg.scheme == "quasistatic" else self.cfg.rt_damping

    # ------------------------------------------------------------------------------------ opening
    def open(self, clock=time.time) -> Scene:
        """Create the run folder and its log, read the compact's manifest and the checkpoint to resume.

        Raises
        ------
        ParameterError
            Resuming with parameters the run may not change (``config.RESUME_MAY_CHANGE``), or a
            checkpoint too old to resume.
        """
        cfg, out = self.cfg, self.out
        self._new_folder = not out.exists()
        try:  # before anything is written: one live process per run folder; overwrite moves a finished run aside
            self.lock, notes = take_folder(out, overwrite=cfg.overwrite, reopen=bool(cfg.extend))
        except RunFolderError as exc:
            raise ParameterError(f"out = {cfg.out!r}: {exc}") from None
        try:
            return self._open(clock, notes)
        except BaseException:
            self.lock.release()
            raise

    def abandon(self) -> None:
        """Give the folder up after :meth:`open` when the run cannot start (e.g. YADE cannot read the state):
        a folder this run created is removed again (it holds only its log), an existing one keeps its content."""
        if getattr(self, "log", None) is not None:
            self.log.close()
        self.lock.release()
        if self._new_folder:
            shutil.rmtree(self.out, ignore_errors=True)

    def _open(self, clock, notes) -> Scene:
        cfg, out = self.cfg, self.out
        (out / "snapshots").mkdir(exist_ok=True)
        self.log = ProgressLog(out / "log.txt", clock=clock)
        for note in notes:
            self.log(note)
        self.clock = clock
        self.t_start = clock()
        self._checkpoint_clock = self.t_start  # wall clock of the last checkpoint (this segment's start before one)
        self.start_commit = git_commit()  # the code this process runs (HEAD may move before it ends)
        self.comp_man = load_manifest(Path(cfg.state), required=True)

        def passed_over(path, problem):
            self.log(f"WARNING: {path.name} failed its checks ({problem}): not resumed from")

        self.resume_from = latest_checkpoint(out, report=passed_over) if (cfg.resume or cfg.extend) else None
        if (cfg.resume or cfg.extend) and self.resume_from is None:
            self.log("resume=1 but no complete checkpoint in the run folder: starting from the compact")
        self.arrays = self.meta = self.ts_prev = None
        if self.resume_from:
            self.arrays, self.meta, self.ts_prev = read_checkpoint(self.resume_from)
            if "parameters" in self.meta:  # only how long, when to stop, what to write and threads may change
                bad = resume_conflicts(self.meta["parameters"], cfg.as_dict())
                if bad:
                    msg = "; ".join(f"{k} = {b!r} (the run has {a!r})" for k, a, b in bad)
                    raise ParameterError(
                        f"disintegration parameters ({cfg.out}): resuming {self.resume_from} with {msg}; "
                        f"allowed to change on resume/extend: {', '.join(sorted(RESUME_MAY_CHANGE))}"
                    )
            else:
                self.log(
                    f"{self.resume_from} predates parameter checks on resume: "
                    "its parameters are not compared with these"
                )
            if "mass0_kg" not in self.arrays:
                commits = ", ".join(self.meta.get("git_commits", [])) or "unknown"
                raise ParameterError(
                    f"{self.resume_from} was written before checkpoints kept the physical masses (mass0_kg); "
                    "resume it with the "
                    f"commit that started it ({commits}) or start the run again"
                )
            if self.finished:  # extend = 1: the run is unfinished again until the extension writes its manifest
                os.replace(out / "manifest.json", out / "manifest.previous.json")
                self.log(
                    "extending the finished run from its kept checkpoint "
                    f"at t = {float(self.meta['front']['time']):.4g} s; "
                    "its manifest is now manifest.previous.json"
                )
        if self.resume_from:
            return Scene(str(self.resume_from / "state.yade.gz"), fresh=False)
        return Scene(cfg.state_file, fresh=True)

    # ------------------------------------------------------------------------------------ set-up
    def _setup(self, engine: Engine) -> None:
        cfg, log = self.cfg, self.log
        self.counters = {"update": 0, "dem_steps": 0, "wall_before": 0.0, "snap_next": 0.0}
        self.engine = engine
        self.material_names = list(self.comp_man["material_names"])
        form = params.load_formulation(cfg.formulation)
        mats = params.load_materials()
        self.liq = params.load_liquid()
        rho_w = params.water_density()
        main_mat = form.main_material
        self.d50 = params.main_d50(form)
        self.d_main = mats[main_mat].diffusivity
        self.rules = PoreSampling.from_params(self.liq.front_model)
        labels = engine.material_labels()
        self.mat_index = np.array([self.material_names.index(m) for m in labels], dtype=np.int64)
        self.n = len(labels)
        pos0, rad0 = engine.positions(), engine.radii()
        resumed = self.resume_from is not None
        meta, arrays = self.meta, self.arrays

        # the domain: particles leaving it stop the run
        if resumed:
            self.domain_lo, self.domain_hi, self.size0 = (
                np.array(meta["domain_lo"]),
                np.array(meta["domain_hi"]),
                float(meta["size0"]),
            )
        else:
            lo0, hi0 = (pos0 - rad0[:, None]).min(axis=0), (pos0 + rad0[:, None]).max(axis=0)
            self.size0 = float(np.max(hi0 - lo0))
            self.domain_lo, self.domain_hi = lo0 - cfg.domain_margin * self.size0, hi0 + cfg.domain_margin * self.size0

        self.equal_mass = cfg.scheme == "quasistatic" and cfg.relax_mass == "equal"
        if not resumed:
            # physical masses and inertia of the compact; they grow by f^3 and f^5 (Eq. 5.10-5.12)
            self.phys_mass0, self.phys_inertia0 = engine.masses().copy(), engine.inertia().copy()
            s = self._mass_scale_factor(rad0)
            inertia_scale = 15.0 / (16.0 * rad0) if cfg.rt_density_scale is None else s
            engine.set_mass(self.phys_mass0 * s, self.phys_inertia0 * inertia_scale[:, None])
            engine.stop()
            log(
                f"mass scaled per particle by {s.min():.3g}..{s.max():.3g} (thesis 3/(4r) rule)"
                if cfg.rt_density_scale is None
                else f"mass scaled by {cfg.rt_density_scale:g}"
            )
            if self.equal_mass:  # numerical masses of the relaxation (config: relax_mass)
                m_num = float(engine.masses().min())
                engine.set_mass(np.full(self.n, m_num), np.repeat((0.4 * m_num * rad0**2)[:, None], 3, axis=1))
                log(
                    f"relax_mass = equal: every sphere integrates with the DEM mass {m_num:.4g} kg "
                    "and inertia 0.4 m r^2"
                )
        else:
            self.phys_mass0, self.phys_inertia0 = arrays["mass0_kg"], arrays["inertia0_kg_m2"]
        self.m_num = float(engine.masses().min())  # with relax_mass = equal: the one numerical mass of every sphere
        # the compact's own Luding materials (thesis or calibrated set, see compaction.config) set the stable step
        self.kp_max = float(engine.kp_max)
        self.dem_params = self.comp_man["parameters"].get(
            "dem_params", "thesis"
        )  # compacts before the parameter: thesis's set
        dt_crit = math.sqrt(self.m_num / self.kp_max)
        engine.dt = cfg.rt_dt if cfg.scheme == "realtime" else cfg.dt_safety * dt_crit
        self.dt_start = engine.dt
        if engine.dt > 0.5 * dt_crit:
            log(f"WARNING: dt = {engine.dt:.3g} s exceeds 0.5 sqrt(m_min/kp) = {0.5 * dt_crit:.3g} s")

        # ------------------------------------------------------------------ swelling, probes, reference state
        materials = [(mats[m].diffusivity, mats[m].q_max, mats[m].true_density) for m in self.material_names]
        r0 = arrays["radius0_m"] if resumed else rad0.copy()
        self.swell = ParticleSwelling(r0, self.mat_index, materials, rho_w)
        pos, rad, pairs, fn, points = self._geometry(with_points=True)
        if resumed:
            self.swell.restore({k: arrays[k] for k in ("tau", "swell_start", "f_w")})
            self.probes_front, self.probes_back = arrays["probes_front"], arrays["probes_back"]
            self.z_top, self.h0, self.eps0, self.z_front0, self.z_back0 = (
                meta[k] for k in ("z_top", "h0", "eps0", "front_probe_z0", "back_probe_z0")
            )
            self.eps0_box = meta.get("eps0_box", math.nan)
            if "probe_z0_front_m" in arrays:
                self.probe_z0_front, self.probe_z0_back = arrays["probe_z0_front_m"], arrays["probe_z0_back_m"]
                self.probe_lost_front, self.probe_lost_back = (
                    arrays["probe_lost_front"].astype(bool),
                    arrays["probe_lost_back"].astype(bool),
                )
            else:
                # checkpoints before per-probe start heights: every probe referred to the mean start height
                # (the old rule)
                self.probe_z0_front = np.full(len(self.probes_front), self.z_front0)
                self.probe_z0_back = np.full(len(self.probes_back), self.z_back0)
                self.probe_lost_front, self.probe_lost_back = (
                    np.zeros(len(self.probes_front), bool),
                    np.zeros(len(self.probes_back), bool),
                )
                log(
                    "checkpoint without per-probe start heights: "
                    "probe displacements refer to the mean start height (mean-height rule)"
                )
        else:
            self.swell.f_w = available_surface_fraction(pos, rad, pairs, points, thesis_rules=cfg.fw_thesis_rules)
            frag0 = fragment_summary(self.n, pairs)
            # probes and the reference surface from the connected tablet (not from a sphere knocked off it at ejection)
            self.probes_front, self.probes_back = select_probes(pos, self.d50, attached=frag0["in_largest"])
            self.z_top = float(pos[frag0["in_largest"], 2].max() + rad.mean())
            lo, hi = _tablet_box(pos, rad, frag0["in_largest"])
            self.h0 = float(hi[2] - lo[2])
            sh = cfg.voxel_box_shrink_d50 * self.d50
            # eps0_box: the thesis's box, corners outside the tablet included; eps0: as porosity_box says
            self.eps0_box, self.eps0 = self._tablet_voxel_porosity(
                lo + sh, hi - sh, _tablet_cylinder(pos, rad, frag0["in_largest"], lo, hi)
            )
            if not math.isfinite(self.eps0):
                self.eps0 = self.eps0_box = float(self.comp_man["results"]["porosity_voxel_final"])
            self.z_front0 = probe_height(pos, self.probes_front)
            self.z_back0 = probe_height(pos, self.probes_back)
            self.probe_z0_front, self.probe_z0_back = pos[self.probes_front, 2].copy(), pos[self.probes_back, 2].copy()
            self.probe_lost_front, self.probe_lost_back = (
                np.zeros(len(self.probes_front), bool),
                np.zeros(len(self.probes_back), bool),
            )
            self.holder_z = math.nan
            if cfg.holder != "none":  # the plane touches the outermost sphere of the tablet's held face
                held = frag0["in_largest"]
                if cfg.holder == "front":
                    self.holder_z = float((pos[held, 2] + rad[held]).max())
                else:
                    self.holder_z = float((pos[held, 2] - rad[held]).min())
                engine.add_holder(self.holder_z, -1 if cfg.holder == "front" else 1)
                log(f"sample holder against the {cfg.holder} face at z = {self.holder_z * 1e6:.1f} um")
        if resumed:
            self.holder_z = float(meta.get("holder_z", math.nan))
        self._setup_break_up(engine, resumed)
        self.formulation_file = params.active_formulation_file()  # a user's file, activated by validate()
        for w in self.formulation_file.warnings if self.formulation_file else ():
            log(f"WARNING: {w}")
        # the run's own warnings, in the log, the manifest, the report and a comparison's ranking
        self.warnings = (
            z_regression_warnings(cfg.formulation, params.load_formulation(cfg.formulation).experimental_porosity)
            if cfg.liquid_mode == "model" and cfg.z_source == "regression"
            else []
        )
        for w in self.warnings:
            log(f"WARNING: {w}")
        if engine.threads != cfg.threads:
            log(
                f"WARNING: threads = {cfg.threads} requested but the engine runs {engine.threads} thread(s); "
                "YADE fixes it at "
                "start-up: yade -j N, yade-batch --job-threads N or a !OMP_NUM_THREADS column"
            )
        log(
            f"disintegration {cfg.formulation}: {self.n} spheres, scheme {cfg.scheme}, front {cfg.liquid_mode}"
            + (f" (z = {cfg.z:.4g}, {cfg.z_source})" if cfg.liquid_mode == "model" else "")
            + (
                f", eps0 = {100 * self.eps0:.2f} %, H0 = {self.h0 * 1e6:.0f} um, dt = {engine.dt:.3g} s, "
                f"f_w mean {self.swell.f_w.mean():.3f}"
            )
        )

        # ------------------------------------------------------------------ front, stop rule, counters
        if cfg.liquid_mode == "power_law":
            law = self.liq.power_law[cfg.formulation]
            self.front = PowerLawFront(PowerLaw(law.a, law.b))
        else:
            w = self.liq.water
            self.front = ModelFront(
                FrontIntegrator(self.eps0, float(r0.mean()), cfg.z, w.surface_tension, w.contact_angle, w.viscosity)
            )
        self.pore_state = FrontPoreState(self.h0, self.rules)
        is_main = self.mat_index == self.material_names.index(main_mat)
        # macro-step bound of each particle's relative radius change: radius_step for the main material,
        # radius_step_minor for the others
        minor = cfg.radius_step if cfg.radius_step_minor is None else cfg.radius_step_minor
        self.radius_step = np.where(is_main, cfg.radius_step, minor)
        # at least one swelling time of a median particle of the main material after the maximum (None: computed)
        self.stop_min_hold = (
            cfg.stop_min_hold
            if cfg.stop_min_hold is not None
            else float(np.median(r0[is_main]) ** 2 / (float(self.swell.f_w[is_main].mean()) * self.d_main))
        )
        self.stop_rule = StopRule(cfg.stop_hold, cfg.stop_rel_tol, self.stop_min_hold)
        self.stop_what = {"front_face": "swelling", "thickness": "thickness", "holder": "holder signal"}[
            cfg.stop_measure
        ]
        if cfg.stop == "max":
            log(
                f"stop: once the front is through and t >= max({1 + cfg.stop_hold:g} t_max, "
                f"t_max + {self.stop_min_hold:.3g} s), t_max of the "
                f"{MEASURE_NAMES[cfg.stop_measure]}"
            )
        self.rows: list[dict] = []
        self.snap_rows: list[dict] = []
        self.commits = [self.start_commit]  # code of every segment of a resumed run, oldest first
        self.revisions = [SCHEME_REVISION[cfg.scheme]]  # scheme revision of every segment (config.SCHEME_REVISION)
        self.r_c = math.nan
        self.eps_wet = self.eps0
        if resumed:
            self.front.restore(meta["front"])
            self.pore_state.r_c = meta["r_c_frozen"]
            self.r_c, self.eps_wet = meta["r_c"], meta["eps_wet"]
            prev = self.ts_prev.to_dict("records")
            self.stop_rule.t, self.stop_rule.s = stop_measure_series(
                prev, cfg.stop_measure
            )  # the measure may change on extend
            self.counters.update(meta["counters"])
            # segments written before dem_wall_s was counted: their wall time is left out of the DEM share
            self.counters.setdefault(
                "dem_wall_uncounted_s", 0.0 if "dem_wall_s" in meta["counters"] else self.counters["wall_before"]
            )
            self.rows = prev
            self.snap_rows = list(meta["snapshots"])
            self.commits[:0] = [c for c in meta.get("git_commits", []) if c != self.start_commit]
            self.revisions[:0] = meta.get("scheme_revisions", [1])  # checkpoints before revisions were recorded: 1
            log(
                f"resumed from {self.resume_from.name} at t = {self.front.time:.4g} s "
                f"(update {self.counters['update']}, {len(self.rows)} rows)"
            )
        self.swell_time_s = float(np.median(r0)) ** 2 / self.d_main  # one swelling time of a median particle [s]
        # the model front's arrival at the bottom is re-estimated every update from its current rate,
        # then frozen once there
        self.t_front_bottom = self.front.law.time_to_depth(self.h0) if cfg.liquid_mode == "power_law" else math.nan
        self.t_expected = self._expected_end(self.t_front_bottom)

    def _setup_break_up(self, engine, resumed):
        """The wet-bond model's ledger of the compaction's bonds, and the fragments carried away so far."""
        cfg, meta, arrays = self.cfg, self.meta, self.arrays
        self.parked = arrays["parked"].astype(bool) if resumed and "parked" in arrays else np.zeros(self.n, bool)
        self.fragment_rows = list(meta.get("fragments", [])) if resumed else []
        self.park_x = float(meta["park_x"]) if resumed and meta.get("park_x") is not None else math.nan
        self.bonds_intact = (math.nan, 0)
        self.hold_force = None  # hold_rule "force"/"static": set once the compact's mean contact force is known
        self.bond_hold_force = None  # the strength below which a bond breaks (_hold_forces)
        self.ledger = None
        if not cfg.wet_bonds:
            return
        if resumed:
            self.ledger = BondLedger.from_state(arrays)
        else:
            c = engine.bonds()
            self.ledger = BondLedger(self.n, c.pairs, c.kc)  # every contact of the compact is a bond
            engine.no_new_adhesion()
        n_bonds = int(np.count_nonzero(self.ledger.kc0 > 0))
        self.log(
            f"wet bonds: {n_bonds} bonds of the compaction (mean kc0 {self.ledger.kc0.mean():.4g} N/m); a wetted one "
            f"weakens to {cfg.wet_bond_factor:g} of kc0 with time constant {cfg.wet_bond_time:g} s; contacts made "
            "from now on do not stick and a broken bond stays broken"
            + ("; fragments no longer held to the tablet are carried away" if cfg.detach == "fragments" else "")
        )

    def _hold_forces(self):
        """``hold_rule = "force"`` or ``"static"``: the compressive force [N] a contact must carry to hold a particle
        on the tablet, the strength [N] below which a bond breaks, and what they are; ``(None, None, "")`` for the
        first rule or without break-up.  Default: the flow's Stokes drag on a D50 sphere at ``flow_speed``, and for
        the compressive force (and the force rule's bonds) ``hold_force_fraction x`` the compact's mean contact
        force where that is larger (a force below the relaxation's resolution is not resolved; the fraction is the
        default resolution, fixed, so that the threshold does not move with ``relax_tol``).  The static rule's
        bond threshold is the drag alone: a bond's strength is physics, not numerics.
        """
        cfg = self.cfg
        if cfg.hold_rule not in ("force", "static"):
            return None, None, ""
        if cfg.hold_force is not None:
            return float(cfg.hold_force), float(cfg.hold_force), "hold_force as given"
        drag = float(drag_force(self.liq.water.viscosity, self.d50, cfg.flow_speed))
        resolution = cfg.hold_force_fraction * self.force_ref_n
        bond = drag if cfg.hold_rule == "static" else max(drag, resolution)
        if drag >= resolution:
            return drag, bond, f"the drag of the liquid at {cfg.flow_speed:g} m/s on a D50 sphere"
        return (
            resolution,
            bond,
            (
                f"hold_force_fraction x the compact's mean contact force, {cfg.hold_force_fraction:g} x "
                f"{self.force_ref_n:.3g} N; "
                f"the drag at {cfg.flow_speed:g} m/s on a D50 sphere, {drag:.3g} N, is below it"
            ),
        )

    def _weaken_bonds(self):
        """Wet-bond model: each bond's adhesion ``min(w_i, w_j) kc0`` at the current time (disintegration.bonds)."""
        if self.ledger is None:
            return
        with self._timed("bonds"):
            cfg = self.cfg
            c = self.engine.bonds()
            w = wet_factor(self.front.time, self.swell.swell_start, cfg.wet_bond_factor, cfg.wet_bond_time)
            kc = self.ledger.strength(c.pairs, c.kc, w)
            if self.bond_hold_force is not None:
                # a bond too weak to hold a particle against the flow is broken, for good
                kc[tensile_strength(kc, c.k2, c.delta0) < self.bond_hold_force] = 0.0
            if cfg.hold_rule == "static":  # an intact bond keeps its dry law in the DEM; its wetness is its strength
                kc = np.where(kc > 0, self.ledger.dry_strength(c.pairs, c.kc), 0.0)
            self.engine.set_adhesion(kc)
            self.bonds_intact = self.ledger.intact(c.pairs, kc)

    def _break_cascade(self):
        """``hold_rule = "static"``: on the relaxed packing, every intact bond whose tension exceeds its wet strength
        (:func:`disintegration.bonds.tensile_strength` of ``min(w_i, w_j) kc0``) breaks for good; the packing is
        relaxed again, until no bond breaks (at most ``break_cascade_max`` times).  The DEM steps it took."""
        cfg = self.cfg
        if self.ledger is None or cfg.hold_rule != "static":
            return 0
        n = 0
        w = wet_factor(self.front.time, self.swell.swell_start, cfg.wet_bond_factor, cfg.wet_bond_time)
        for _ in range(cfg.break_cascade_max):
            with self._timed("bonds"):
                c = self.engine.bonds()
                kc0 = self.ledger.dry_strength(c.pairs, c.kc)
                p = np.asarray(c.pairs, dtype=np.int64).reshape(-1, 2)
                wet = kc0 * np.minimum(w[p[:, 0]], w[p[:, 1]])
                broken = (kc0 > 0) & (-c.fn > tensile_strength(wet, c.k2, c.delta0))
                if not broken.any():
                    break
                self.engine.set_adhesion(np.where(broken, 0.0, c.kc))
                self.counters["static_breaks"] = self.counters.get("static_breaks", 0) + int(broken.sum())
            n += self._relax()
        else:
            self.log(f"WARNING: bonds still breaking after break_cascade_max = {cfg.break_cascade_max} relaxations")
        return n

    def _detach(self):
        """``detach = "fragments"``: every fragment no longer held to the largest one (by dry mass) is carried
        away - its spheres parked apart, outside the domain, frozen at their size - and recorded.  Held: as
        ``hold_rule`` says (:func:`disintegration.bonds.holding_pairs`)."""
        if self.cfg.detach != "fragments":
            return 0
        with self._timed("detach"):
            engine = self.engine
            c = engine.bonds()
            if self.ledger is not None:
                self.bonds_intact = self.ledger.intact(c.pairs, c.kc)
            # the largest fragment by the dry mass still here (a parked sphere may outweigh a late remnant)
            frag = fragment_summary(self.n, holding_pairs(c, self.hold_force), volumes=self.phys_mass0 * ~self.parked)
            gone = ~frag["in_largest"] & ~self.parked
            if not gone.any():
                return 0
            pos, rad = engine.positions(), engine.radii()
            labels = frag["labels"]
            total = float(self.phys_mass0.sum())
            for lab in np.unique(labels[gone]):
                members = np.flatnonzero((labels == lab) & gone)
                self.fragment_rows.append(
                    {
                        "fragment": len(self.fragment_rows),
                        "update": self.counters["update"],
                        "time_s": self.front.time,
                        "particles": int(members.size),
                        "dry_mass_kg": float(self.phys_mass0[members].sum()),
                        "mass_fraction": float(self.phys_mass0[members].sum() / total),
                        **{
                            f"particles_{m}": int((self.mat_index[members] == k).sum())
                            for k, m in enumerate(self.material_names)
                        },
                    }
                )
            idx = np.flatnonzero(gone)
            spacing = 3.0 * float(rad.max())  # parked radii stay as they are (_apply_radii)
            if not math.isfinite(self.park_x):
                self.park_x = float(self.domain_hi[0]) + self.size0
            xs = self.park_x + spacing * np.arange(idx.size)
            self.park_x = float(xs[-1] + spacing)
            where = np.column_stack([xs, np.full(idx.size, float(self.domain_hi[1]) + self.size0), pos[idx, 2]])
            engine.park(idx, where)
            self.parked[idx] = True
            n_new = int(np.unique(labels[gone]).size)
            self.log(
                f"{n_new} fragment(s) carried away ({idx.size} spheres, "
                f"{100 * self.phys_mass0[idx].sum() / total:.2f} % of the mass); "
                f"{100 * self.phys_mass0[self.parked].sum() / total:.1f} % carried away so far"
            )
            return n_new

    def _mass_scale_factor(self, radii):
        """Density scaling of the scheme: the thesis's 3/(4 r) per particle (r in m), or one explicit factor."""
        if self.cfg.rt_density_scale is not None:
            return np.full(radii.size, self.cfg.rt_density_scale)
        return 3.0 / (4.0 * radii)

    def _t_through(self, row) -> float:
        """Physical time [s] at which the front will have wetted every particle: now if it has, else when it reaches
        the bottom of the tablet as it is now (swollen, so later than the dry height's ``t_front_bottom``); the
        progress line's ETA counts short steps until then (:func:`~disintegration.macro.remaining_wall_s`)."""
        front = self.front
        if row["wetted_fraction"] >= 0.999:
            return front.time
        height = row["tablet_height_m"]
        height = max(height, self.h0) if math.isfinite(height) else self.h0
        return front.time + front.time_for_advance(max(height - front.depth, 0.0), self.r_c, self.eps_wet)

    def _expected_end(self, t_bottom):
        """Physical time [s] the progress line counts to: with stop = max the stop rule's wait after the front
        reaches the bottom (t_bottom [s]) plus one swelling time, or later if the series so far says so
        (:func:`~disintegration.macro.expected_end_s`); with stop = disintegrated where the largest fragment's
        recent decline reaches the threshold (:func:`~disintegration.macro.disintegration_end_s`)."""
        cfg = self.cfg
        if cfg.stop == "disintegrated" and self.rows:
            recent = self.rows[-(ETA_WINDOW + 1) :]
            t, f = [r["time_s"] for r in recent], [r["largest_fragment_mass_fraction"] for r in recent]
            return disintegration_end_s(t, f, cfg.disintegrated_below, cfg.end_time)
        rule = self.stop_rule if cfg.stop == "max" else None
        return expected_end_s(cfg.end_time, t_bottom, self.swell_time_s, rule)

    # ------------------------------------------------------------------------------------ measurements
    def _wall(self) -> float:
        return self.counters["wall_before"] + self.clock() - self.t_start

    @contextlib.contextmanager
    def _timed(self, phase: str):
        """Count the wall time of the block in ``counters["wall_<phase>_s"]`` (the profile of an update)."""
        t0 = self.clock()
        try:
            yield
        finally:
            key = f"wall_{phase}_s"
            self.counters[key] = self.counters.get(key, 0.0) + self.clock() - t0

    def _geometry(self, with_points=False):
        """Particles and contacts; contact points only when f_w is recomputed."""
        with self._timed("read"):
            pairs, fn, points = self.engine.contacts(with_points=with_points)
            return self.engine.positions(), self.engine.radii(), pairs, fn, points

    def _voxel_porosity(self, start, end):
        if np.any(np.asarray(end) - np.asarray(start) <= 0):
            return math.nan
        with self._timed("voxels"):
            lo, hi = tuple(map(float, start)), tuple(map(float, end))
            return float(self.engine.voxel_porosity(int(self.cfg.voxel_resolution), lo, hi))

    def _tablet_voxel_porosity(self, start, end, cylinder):
        """Voxel porosity in the box, and the tablet's: with porosity_box = 'in_cylinder' without the box's share
        outside the tablet's ``cylinder`` (axis, radius: :func:`_tablet_cylinder`)."""
        eps = self._voxel_porosity(start, end)
        if self.cfg.porosity_box == "thesis" or not math.isfinite(eps):
            return eps, eps
        return eps, porosity_inside_cylinder(eps, box_outside_fraction(start, end, *cylinder))

    def _pore_cells(self, pos, rad, in_tab):
        """Pore cells of the connected tablet (liquid/cells.py) whose centre lies within its
        particle centres' extent (thesis filter)."""
        with self._timed("cells"):
            empty = (np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0))
            if np.count_nonzero(in_tab) < 5:  # a tablet broken down to a few spheres has no pore space to speak of
                return empty
            try:
                cells = triangulate(pos[in_tab], rad[in_tab])
            except QhullError:  # the remnant is flat (one layer of spheres)
                return empty
            c = cells.centre
            inside = np.all((c >= pos[in_tab].min(axis=0)) & (c <= pos[in_tab].max(axis=0)), axis=1)
            cells = cells.select(inside)
            return cells.centre, cells.inscribed_radius, cells.porosity, cells.volume

    def _wetted_box_porosity(self, pos, rad, in_tab):
        lo, hi = _tablet_box(pos, rad, in_tab)
        sh = self.cfg.voxel_box_shrink_d50 * self.d50
        z_front = self.z_top - self.front.depth
        cyl = _tablet_cylinder(pos, rad, in_tab, lo, hi)
        return (
            self._tablet_voxel_porosity(lo + sh, hi - sh, cyl)[1],
            self._tablet_voxel_porosity((lo[0] + sh, lo[1] + sh, max(z_front, lo[2] + sh)), hi - sh, cyl)[1],
        )

    def _measure(self, pos, rad, pairs, fn, need_cells):
        """One row of the time series (and the cell arrays when the triangulation ran)."""
        cfg, front, counters, rules = self.cfg, self.front, self.counters, self.rules
        frag = fragment_summary(self.n, pairs, self.mat_index, len(self.material_names))
        in_tab = frag["in_largest"]
        lo, hi = _tablet_box(pos, rad, in_tab)
        eps_tab = eps_wetv = math.nan
        if cfg.porosity_every and counters["update"] % cfg.porosity_every == 0 or cfg.wetted_porosity == "voxel":
            eps_tab, eps_wetv = self._wetted_box_porosity(pos, rad, in_tab)
        cells = None
        n_cells, mean_pore, eps_cells = 0, math.nan, math.nan
        if need_cells:
            cells = self._pore_cells(pos, rad, in_tab)
            c, cr, cp, _ = cells
            n_cells = int(c.shape[0])
            keep = cr < rules.max_pore_radius
            mean_pore = float(cr[keep].mean()) if np.any(keep) else math.nan
            if n_cells:  # none: the tablet broke down to a remnant without pores; the pore state stays as it was
                self.r_c = self.pore_state.update(c[:, 2], cr, self.z_top, front.depth)
                eps_cells = wetted_porosity(c[:, 2], cp, cr, self.z_top, front.depth, self.eps0, rules)
        if cfg.liquid_mode == "model":
            if cfg.wetted_porosity == "voxel":
                self.eps_wet = (
                    self.eps0
                    if front.depth <= rules.initial_porosity_depth or not math.isfinite(eps_wetv)
                    else eps_wetv
                )
            elif math.isfinite(eps_cells):
                self.eps_wet = eps_cells
            if not math.isfinite(self.r_c) and n_cells:
                keep = cells[1] < rules.max_pore_radius
                self.r_c = self.pore_state.r_c = float(cells[1][keep].mean())
        # face heights: the start height plus the mean displacement of the probes still attached (measures.probes)
        # (a probe that has left the tablet stays out: measures.probes.still_attached)
        fz = self.z_front0 + probe_displacement(
            pos,
            self.probes_front,
            self.probe_z0_front,
            still_attached(self.probes_front, in_tab, self.probe_lost_front),
        )
        bz = self.z_back0 + probe_displacement(
            pos, self.probes_back, self.probe_z0_back, still_attached(self.probes_back, in_tab, self.probe_lost_back)
        )
        swelling_m = fz - self.z_front0 if math.isfinite(fz) else math.nan
        fmag = np.linalg.norm(fn, axis=1) if len(fn) else np.zeros(1)
        row = {
            "update": counters["update"],
            "time_s": front.time,
            "front_depth_m": front.depth,
            "z_front_m": self.z_top - front.depth,
            "r_c_m": self.r_c,
            "capillary_pressure_Pa": front.pc,
            "permeability_m2": front.permeability,
            "eps_wetted": self.eps_wet if cfg.liquid_mode == "model" else math.nan,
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
            "thickness_swelling_m": (fz - bz) - (self.z_front0 - self.z_back0)
            if math.isfinite(fz) and math.isfinite(bz)
            else math.nan,
            # the face opposite the holder, away from it (config: Sample holder); NaN without a holder
            "holder_signal_m": (self.z_back0 - bz if cfg.holder == "front" else fz - self.z_front0)
            if cfg.holder != "none"
            else math.nan,
            "swelling_normalised": math.nan,
            "t_star": float(normalised_time(front.time, self.d_main, self.h0)),
            "wetted_fraction": float(self.swell.wet.mean()),
            "released_fraction": frag["released_fraction"],
            "escaped_particles": counters.get("escaped", 0),
            **{f"released_fraction_{m}": v for m, v in zip(self.material_names, frag["released_fraction_by_material"])},
            "largest_fragment_fraction": frag["largest_fraction"],
            "fragments": frag["fragments"],
            # break-up (disintegration.bonds): by dry mass; carried away = detach = 'fragments'
            "largest_fragment_mass_fraction": self._largest_mass_fraction(frag["labels"]),
            "carried_away_fraction": float(self.phys_mass0[self.parked].sum() / self.phys_mass0.sum())
            if self.n
            else 0.0,
            **{
                f"carried_away_fraction_{m}": float(
                    self.phys_mass0[self.parked & (self.mat_index == k)].sum()
                    / max(self.phys_mass0[self.mat_index == k].sum(), 1e-300)
                )
                for k, m in enumerate(self.material_names)
            },
            "fragments_carried_away": len(self.fragment_rows),
            "bonds_intact_fraction": self.bonds_intact[0] / self.bonds_intact[1] if self.bonds_intact[1] else math.nan,
            "force_mean_N": float(fmag.mean()),
            "force_max_N": float(fmag.max()),
            "dem_steps": counters["dem_steps"],
            "relax_steps": counters["relax_steps_last"] if "relax_steps_last" in counters else 0,
            "relax_capped": counters.get("relax_capped", 0),
            "relax_floored": counters.get("relax_floored", 0),
            "unbalanced_force": float(self.engine.unbalanced_force()),
            "dem_dt_s": self.engine.dt,
            "wall_s": self._wall(),
        }
        return row, frag, cells

    def _largest_mass_fraction(self, labels):
        """The largest fragment's share of the tablet's dry mass (fragments carried away not counted as
        candidates: each is recorded in fragments.csv)."""
        if not self.n:
            return math.nan
        here = self.phys_mass0 * ~self.parked
        return float(np.bincount(labels, weights=here).max(initial=0.0) / self.phys_mass0.sum())

    def _check_speeds(self, vel):
        vmax = float(np.linalg.norm(vel, axis=1).max()) if len(vel) else 0.0
        if not math.isfinite(vmax):
            raise InvalidSimulation("NaN in particle velocities")
        if vmax > self.cfg.max_speed:
            raise InvalidSimulation(
                f"a particle moves at {vmax:.3g} m/s > max_speed = {self.cfg.max_speed} m/s (exploding packing)"
            )

    def _check_valid(self, pos, rad, pairs):
        """Stop on NaN, exploding speeds or contact-bearing particles outside the domain.

        Released particles (no contact) that fly out of the domain - the real-time
        scheme launches some - are frozen where they are and counted as escaped.
        """
        cfg, counters = self.cfg, self.counters
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rad))):
            raise InvalidSimulation("NaN in particle positions or radii")
        if cfg.scheme == "realtime":  # the quasi-static relaxation checks speeds before it stops the packing
            self._check_speeds(self.engine.velocities())
        out = np.any((pos < self.domain_lo) | (pos > self.domain_hi), axis=1) & ~self.parked
        if np.any(out):
            free = np.bincount(np.asarray(pairs, dtype=np.int64).ravel(), minlength=self.n) == 0
            if np.any(out & ~free):
                raise InvalidSimulation(
                    f"{int((out & ~free).sum())} particle(s) in contact left the domain "
                    f"(domain_margin = {cfg.domain_margin} tablet sizes)"
                )
            for k in np.flatnonzero(out):
                if self.engine.freeze(int(k)):
                    counters["escaped"] = counters.get("escaped", 0) + 1
                    self.log(f"released particle {int(k)} left the domain: frozen there ({counters['escaped']} so far)")

    # ------------------------------------------------------------------------------------ outputs
    def _write_snapshot(self, pos, rad, pairs, fn_body, frag, cells):
        k = len(self.snap_rows)
        swell, front, engine = self.swell, self.front, self.engine
        data = dict(
            time_s=np.array(front.time),
            front_depth_m=np.array(front.depth),
            z_top_m=np.array(self.z_top),
            position_m=pos,
            radius_m=rad,
            radius0_m=swell.r0,
            mass_kg=self.phys_mass0 * (rad / swell.r0) ** 3,
            inertia_kg_m2=self.phys_inertia0 * ((rad / swell.r0) ** 5)[:, None],
            dem_mass_kg=engine.masses(),
            dem_inertia_kg_m2=engine.inertia(),
            material_index=self.mat_index,
            material_names=np.array(self.material_names),
            force_N=fn_body,
            swell_start_s=swell.swell_start,
            f_w=swell.f_w,
            in_largest_fragment=frag["in_largest"],
            carried_away=self.parked,
            contact_pair=pairs,
        )
        if self.ledger is not None:  # the wet-bond model's view of the contacts (disintegration.bonds)
            c = engine.bonds()
            kc0 = self.ledger.compaction_kc0(c.pairs)
            data.update(
                bond_pair=c.pairs,
                bond_kc_N_m=c.kc,
                bond_compaction_pair=kc0 > 0,  # a pair the compaction bonded (broken since if its kc is 0)
                bond_kc0_N_m=kc0,
                bond_pressed=c.pressed,
                bond_normal_force_N=c.fn,
                bond_tensile_strength_N=tensile_strength(c.kc, c.k2, c.delta0),
            )
        if cells is not None:
            data.update(cell_centre_m=cells[0], cell_radius_m=cells[1], cell_porosity=cells[2], cell_volume_m3=cells[3])
        name = f"snap_{k:04d}.npz"
        write_npz(self.out / "snapshots" / name, data)
        self.snap_rows.append(
            {"snapshot": k, "time_s": front.time, "front_depth_m": front.depth, "file": f"snapshots/{name}"}
        )
        if self.cfg.vtk:  # ParaView: vtk/particles.pvd, one .vtp per snapshot at its physical time
            write_particles(
                self.out / "vtk" / f"particles_{k:04d}.vtp",
                pos,
                {
                    "radius_m": rad,
                    "radius0_m": swell.r0,
                    "swelling_ratio": rad / swell.r0,
                    "wetted": swell.wet,
                    "material_index": self.mat_index.astype(np.int64),
                    "f_w": swell.f_w,
                    "in_largest_fragment": frag["in_largest"],
                    "carried_away": self.parked,
                    "velocity_m_s": engine.velocities(),
                },
                {"material_names": self.material_names},
            )
            write_collection(
                self.out / "vtk" / "particles.pvd",
                [(r["time_s"], f"particles_{r['snapshot']:04d}.vtp") for r in self.snap_rows],
            )
        write_csv(self.out / "snapshots" / "index.csv", pd.DataFrame(self.snap_rows))

    def _write_fragments(self):
        """``fragments.csv``: one row per fragment carried away (only with detach = 'fragments')."""
        if self.cfg.detach != "fragments":
            return
        cols = ["fragment", "update", "time_s", "particles", "dry_mass_kg", "mass_fraction"] + [
            f"particles_{m}" for m in self.material_names
        ]
        write_csv(self.out / "fragments.csv", pd.DataFrame(self.fragment_rows, columns=cols))

    def _finish_rows(self):
        df = pd.DataFrame(self.rows)
        if len(df):
            smax = np.nanmax(df["swelling_m"].to_numpy()) if np.any(np.isfinite(df["swelling_m"])) else math.nan
            df["swelling_normalised"] = (
                df["swelling_m"] / smax if smax and math.isfinite(smax) and smax > 0 else math.nan
            )
        return df

    def _checkpoint_due(self) -> bool:
        """Every ``checkpoint_every`` updates, and once ``checkpoint_every_s`` of wall time has passed since the last
        checkpoint (or the segment's start): at thesis scale 50 updates are 10-15 minutes on one thread, all of which
        a killed run would do again."""
        cfg = self.cfg
        if self.counters["update"] % cfg.checkpoint_every == 0:
            return True
        return bool(cfg.checkpoint_every_s) and self.clock() - self._checkpoint_clock >= cfg.checkpoint_every_s

    def _checkpoint(self):
        with self._timed("checkpoint"):
            self._write_checkpoint()
        self._checkpoint_clock = self.clock()

    def _write_checkpoint(self):
        swell = self.swell
        meta = {
            "domain_lo": self.domain_lo,
            "domain_hi": self.domain_hi,
            "size0": self.size0,
            "z_top": self.z_top,
            "h0": self.h0,
            "eps0": self.eps0,
            "eps0_box": self.eps0_box,
            "front_probe_z0": self.z_front0,
            "back_probe_z0": self.z_back0,
            "holder_z": self.holder_z,
            "front": self.front.state(),
            "r_c_frozen": self.pore_state.r_c,
            "r_c": self.r_c,
            "eps_wet": self.eps_wet,
            "stop_t": self.stop_rule.t,
            "stop_s": self.stop_rule.s,
            "counters": {**self.counters, "wall_before": self._wall()},
            "snapshots": self.snap_rows,
            "git_commits": self.commits,
            "scheme_revisions": self.revisions,
            "parameters": self.cfg.as_dict(),
            "fragments": self.fragment_rows,
            "park_x": self.park_x if math.isfinite(self.park_x) else None,
        }
        arrays = {
            "radius0_m": swell.r0,
            "mass0_kg": self.phys_mass0,
            "inertia0_kg_m2": self.phys_inertia0,
            "probes_front": self.probes_front,
            "probes_back": self.probes_back,
            "probe_z0_front_m": self.probe_z0_front,
            "probe_z0_back_m": self.probe_z0_back,
            "probe_lost_front": self.probe_lost_front,
            "probe_lost_back": self.probe_lost_back,
            "parked": self.parked,
            **swell.state(),
            **(self.ledger.state() if self.ledger is not None else {}),
        }
        write_checkpoint(self.out, self.engine.save_state, arrays, meta, pd.DataFrame(self.rows))

    # ------------------------------------------------------------------------------------ one update
    def _set_radii(self, new_r):
        """Apply radii; DEM mass x f^3 and all inertia components x f^5 (Eq. 5.10-5.12), or, with equal
        numerical masses, the inertia 0.4 m_num r^2 of the new radius."""
        with self._timed("radii"):
            self._apply_radii(new_r)

    def _apply_radii(self, new_r):
        if self.parked.any():  # a fragment carried away keeps the size it left with
            new_r = np.where(self.parked, self.engine.radii(), new_r)
        f = new_r / self.engine.radii()
        idx = np.flatnonzero(f != 1.0)
        if self.equal_mass:
            self.engine.resize(
                idx, new_r[idx], inertia=np.repeat((0.4 * self.m_num * new_r[idx] ** 2)[:, None], 3, axis=1)
            )
        else:
            self.engine.resize(idx, new_r[idx], mass_factor=f[idx] ** 3, inertia_factor=f[idx] ** 5)
        self.engine.redetect(self.domain_hi + self.size0)

    def _update_time_step(self):
        """Quasi-static scheme: ``dt = dt_safety sqrt(m_min/kp)`` from the current DEM masses.

        Swelling multiplies the DEM masses by f^3, so the stable step grows during
        a run (about f^1.5 = 2x once the CCS particles have swollen).  Recomputing
        it after every radius update uses that, and makes a resumed run step like
        an uninterrupted one.  The real-time scheme keeps the thesis's dt.
        """
        if self.cfg.scheme == "quasistatic" and not self.equal_mass:
            self.engine.dt = self.cfg.dt_safety * math.sqrt(float(self.engine.masses().min()) / self.kp_max)

    def _run_dem(self, n):
        """``n`` DEM steps; their wall time is counted (``dem_wall_s``: the rest of an update is Python)."""
        t0 = self.clock()
        self.engine.run(int(n))
        self.counters["dem_wall_s"] = self.counters.get("dem_wall_s", 0.0) + self.clock() - t0

    def _grow(self, target):
        """Continuation (``growth_steps`` > 0): go from the current radii to ``target`` in equal increments,
        ``growth_chunk`` DEM steps after each, over ``growth_steps`` steps; the last increment (``target``
        itself) is left to the caller, which relaxes after it.  Returns the DEM steps run."""
        cfg = self.cfg
        start = self.engine.radii()
        parts = max(1, int(round(cfg.growth_steps / cfg.growth_chunk)))
        n = 0
        for j in range(1, parts):
            self._set_radii(start + (target - start) * (j / parts))
            self._update_time_step()
            self._run_dem(cfg.growth_chunk)
            n += cfg.growth_chunk
        return n

    def _predict(self) -> int:
        """The relaxation's linear predictor (:mod:`disintegration.predictor`): one DEM step gives the forces of the
        grown packing, one sparse solve of its contact network the displacements that balance them; returns the
        DEM steps taken (1)."""
        engine = self.engine
        self._run_dem(1)
        t0 = time.perf_counter()
        pairs, k, ks = engine.contact_stiffness()
        shear = ks if self.cfg.relax_predictor == "linear_shear" else None
        u = equilibrium_displacement(
            engine.positions(), pairs, k, engine.body_forces(), engine.radii(), shear_stiffness=shear
        )
        engine.displace(u)
        self.counters["wall_predictor_s"] = self.counters.get("wall_predictor_s", 0.0) + time.perf_counter() - t0
        return 1

    def _relax(self):
        """Quasi-static relaxation: run DEM until the residual force is below relax_tol times
        max(mean contact force, force floor) (macro.relaxation_converged), or the step cap."""
        cfg, counters, engine = self.cfg, self.counters, self.engine
        n = self._predict() if cfg.relax_predictor != "none" else 0
        floor = cfg.relax_force_floor * self.force_ref_n
        while n < cfg.relax_max_steps:
            self._run_dem(cfg.relax_chunk)
            n += cfg.relax_chunk
            if n < cfg.relax_min_steps:
                continue
            ub = engine.unbalanced_force()
            if ub < cfg.relax_tol:
                break
            if floor > 0 and relaxation_converged(ub, engine.mean_force(), cfg.relax_tol, floor):
                counters["relax_floored"] = counters.get("relax_floored", 0) + 1
                break
        else:
            counters["relax_capped"] = counters.get("relax_capped", 0) + 1
            self.log(
                f"WARNING: relaxation stopped at relax_max_steps = {cfg.relax_max_steps} with unbalanced force "
                f"{engine.unbalanced_force():.3g} > relax_tol = {cfg.relax_tol} "
                f"({counters['relax_capped']} times so far)"
            )
        self._check_speeds(engine.velocities())
        # the relaxed packing is at rest: its fictitious kinetic energy is not carried into the next step
        # (local damping acts on forces only, so a particle pushed free would otherwise drift forever)
        engine.stop()
        return n

    def _wet_new(self, pos, t_old):
        """Wet the dry particles the front has passed; their start is the exact crossing time
        (quasistatic) or now (realtime)."""
        front, swell = self.front, self.swell
        depth = self.z_top - pos[:, 2]
        crossed = (~swell.wet) & (depth <= front.depth)
        if self.cfg.scheme == "quasistatic":
            start = np.clip(front.crossing_time(np.maximum(depth, 0.0)), t_old, front.time)
        else:
            start = np.full(depth.size, front.time)
        return swell.wet_particles(crossed, start)

    def _snapshot_due(self, t):
        return t + 1e-12 >= self.counters["snap_next"]

    def _next_event_time(self):
        cfg, now = self.cfg, self.front.time
        times = [cfg.end_time]
        if cfg.snapshot_interval > 0:
            times.append(self.counters["snap_next"])
        times += [s for s in cfg.snapshot_times if s > now + 1e-12]
        ahead = [t for t in times if t > now + 1e-12]
        return min(ahead) if ahead else cfg.end_time

    def _bump_snapshot_clock(self, t):
        cfg = self.cfg
        future = [s for s in cfg.snapshot_times if s > t + 1e-12]
        nxt = (
            (math.floor(t / cfg.snapshot_interval + 1e-9) + 1) * cfg.snapshot_interval
            if cfg.snapshot_interval > 0
            else math.inf
        )
        self.counters["snap_next"] = min([nxt] + future)

    def _record_update(self, pos, rad, pairs, fn):
        cfg, front, counters = self.cfg, self.front, self.counters
        need_cells = cfg.liquid_mode == "model" or (cfg.cells_every and counters["update"] % cfg.cells_every == 0)
        snap = self._snapshot_due(front.time) or counters["update"] == 0
        with self._timed("measure"):
            row, frag, cells = self._measure(pos, rad, pairs, fn, need_cells or snap)
        self.rows.append(row)
        front_done = front.depth >= self.h0 or row["wetted_fraction"] >= 0.999
        measured = row[MEASURE_COLUMNS[cfg.stop_measure]]
        stop = cfg.stop == "max" and self.stop_rule.update(
            front.time, measured if math.isfinite(measured) else 0.0, front_done
        )
        broken_up = cfg.stop == "disintegrated" and row["largest_fragment_mass_fraction"] < cfg.disintegrated_below
        done = stop or broken_up or front.time >= cfg.end_time - 1e-12
        if snap or done:
            with self._timed("snapshot"):
                self._write_snapshot(pos, rad, pairs, self.engine.body_forces(), frag, cells)
            self._bump_snapshot_clock(front.time)
        if snap or done or counters["update"] % cfg.checkpoint_every == 0:  # rewriting it every update grows as rows^2
            with self._timed("timeseries"):
                write_csv(self.out / "timeseries.csv", self._finish_rows())
                self._write_fragments()
        if cfg.liquid_mode == "model":
            if not front_done:
                self.t_front_bottom = front.time + front.time_for_advance(
                    max(self.h0 - front.depth, 0.0), self.r_c, self.eps_wet
                )
            else:  # there: the time it got there (or the last estimate, if that was earlier)
                self.t_front_bottom = (
                    front.time if not math.isfinite(self.t_front_bottom) else min(self.t_front_bottom, front.time)
                )
        self.t_expected = self._expected_end(self.t_front_bottom)  # every update: the series so far move it on
        frac = min(0.99, front.time / self.t_expected) if self.t_expected > 0 else 0.0
        self._recent_walls = (getattr(self, "_recent_walls", []) + [self.clock()])[-(ETA_WINDOW + 1) :]
        self._recent_times = (getattr(self, "_recent_times", []) + [front.time])[-(ETA_WINDOW + 1) :]
        eta = ProgressLog.ESTIMATE
        if len(self._recent_walls) > ETA_WINDOW and not done:
            per_update = (self._recent_walls[-1] - self._recent_walls[0]) / ETA_WINDOW
            recent_step = (self._recent_times[-1] - self._recent_times[0]) / ETA_WINDOW
            longest = cfg.dt_max if cfg.scheme == "quasistatic" else cfg.update_steps * cfg.rt_dt
            eta = remaining_wall_s(front.time, self.t_expected, longest, per_update, self._t_through(row), recent_step)
        self.log(
            f"update {counters['update']:5d} t = {front.time:8.4f} s L = {front.depth * 1e6:7.1f} um "
            f"wet {100 * row['wetted_fraction']:5.1f} % "
            f"swelling {row['swelling_m'] * 1e6:7.2f} um released {100 * row['released_fraction']:5.2f} % "
            + (
                f"largest fragment {100 * row['largest_fragment_mass_fraction']:5.1f} % "
                if cfg.detach == "fragments"
                else ""
            )
            + (
                f"relax {row['relax_steps']:5d} steps"
                if cfg.scheme == "quasistatic"
                else f"{row['relax_steps']} DEM steps"
            ),
            1.0 if done else frac,
            eta_s=eta,
        )
        if not done:
            return None
        if broken_up:
            return f"disintegrated (largest fragment below {100 * cfg.disintegrated_below:g} % of the mass)"
        return (self.stop_what + " maximum passed") if stop else "end_time reached"

    def _step(self):
        """One update: advance the front and the swelling, apply the radii, relax (or run) the DEM."""
        cfg, front, swell, counters, engine = self.cfg, self.front, self.swell, self.counters, self.engine
        counters["update"] += 1
        t_old = front.time
        if cfg.fw_policy == "each_update" and counters["update"] > 1:
            pos, rad, pairs, _, points = self._geometry(with_points=True)
            with self._timed("fw"):
                fw = available_surface_fraction(pos, rad, pairs, points, thesis_rules=cfg.fw_thesis_rules)
            swell.f_w = np.where(swell.wet, fw, swell.f_w)
        if cfg.scheme == "quasistatic":
            with self._timed("swelling"):
                pos = engine.positions()
                dt = choose_interval(
                    front,
                    swell,
                    self.z_top - pos[:, 2],
                    radius_step=self.radius_step,
                    front_step=cfg.front_step_d50 * self.d50,
                    dt_max=cfg.dt_max,
                    dt_min=cfg.dt_min,
                    pore=(self.r_c, self.eps_wet),
                    until=self._next_event_time(),
                )
                front.advance(dt, self.r_c, self.eps_wet)
                self._wet_new(pos, t_old)
                swell.advance(t_old, front.time)
            target = swell.radii()
            n = self._grow(target) if cfg.growth_steps > 0 else 0
            self._set_radii(target)
            self._update_time_step()
            self._weaken_bonds()
            n += self._relax()
            n += self._break_cascade()
        else:
            n = cfg.update_steps
            self._run_dem(n)
            front.advance(n * engine.dt, self.r_c, self.eps_wet)
            pos = engine.positions()
            swell.advance(t_old, front.time)  # particles wetted earlier grow from their start
            self._wet_new(pos, t_old)  # newly wetted ones start now (thesis)
            self._set_radii(swell.radii())
            self._weaken_bonds()
        counters["dem_steps"] += n
        counters["relax_steps_last"] = n

    # ------------------------------------------------------------------------------------ the run
    def execute(self, engine: Engine) -> int:
        """Set up on ``engine`` (after :meth:`open`), run to the stop rule or ``end_time``, write the results.

        Returns the exit code: :data:`EXIT_DONE`, or :data:`EXIT_INVALID` when the simulation became
        invalid (NaN, exploding speeds, particles in contact leaving the domain; the last good
        checkpoint is kept).  Any other error is logged and raised.
        """
        try:
            return self._execute(engine)
        finally:
            self.lock.release()

    def _execute(self, engine: Engine) -> int:
        self._setup(engine)
        cfg, counters, log = self.cfg, self.counters, self.log
        stop_reason = None
        try:
            if not self.rows:  # t = 0
                counters["relax_steps_last"] = 0
                self._run_dem(1)
                counters["dem_steps"] += 1
                pos, rad, pairs, fn, _ = self._geometry()
                self._check_valid(pos, rad, pairs)
                stop_reason = self._record_update(pos, rad, pairs, fn)
                self._checkpoint()
            # force scale of the relaxation floor: the mean contact force of the compact at t = 0
            # (kept in the time series)
            self.force_ref_n = float(self.rows[0]["force_mean_N"])
            self.hold_force, self.bond_hold_force, hold_basis = self._hold_forces()
            if hold_basis:
                log(
                    f"fragments: held by a bond or a compressive contact of at least {self.hold_force:.3g} N "
                    f"({hold_basis}); a bond breaks once its wet strength is below {self.bond_hold_force:.3g} N"
                )
            if cfg.scheme == "quasistatic" and cfg.relax_force_floor > 0:
                log(
                    f"relaxation: unbalanced force < {cfg.relax_tol:g}, or mean residual force < {cfg.relax_tol:g} x "
                    f"{cfg.relax_force_floor:g} x {self.force_ref_n:.3g} N (force floor)"
                )
            while stop_reason is None:
                self._step()
                self._detach()
                pos, rad, pairs, fn, _ = self._geometry()
                self._check_valid(pos, rad, pairs)
                stop_reason = self._record_update(pos, rad, pairs, fn)
                if stop_reason or self._checkpoint_due():
                    self._checkpoint()
        except InvalidSimulation as exc:
            log(f"FAILED: {exc} at t = {self.front.time:.4g} s; last good checkpoint kept in {self.out / 'checkpoint'}")
            log.close()
            return EXIT_INVALID
        except Exception as exc:
            log(f"FAILED: {type(exc).__name__}: {exc}")
            raise
        self._finish(stop_reason)
        return EXIT_DONE

    def _finish(self, stop_reason):
        cfg, counters, engine = self.cfg, self.counters, self.engine
        df = self._finish_rows()
        write_csv(self.out / "timeseries.csv", df)
        self._write_fragments()
        t = df["time_s"].to_numpy()
        s = df["swelling_m"].fillna(0.0).to_numpy()
        t_max, s_max = swelling_maximum(t, s, cfg.stop_rel_tol)
        h = df["thickness_swelling_m"].to_numpy(dtype=float)
        t_max_h = swelling_maximum(t, h, cfg.stop_rel_tol)[0] if np.isfinite(h).sum() >= 2 else math.nan
        h_max = float(np.nanmax(h)) if np.isfinite(h).any() else math.nan
        g = df["holder_signal_m"].to_numpy(dtype=float) if "holder_signal_m" in df else np.full(len(df), np.nan)
        t_max_g = swelling_maximum(t, g, cfg.stop_rel_tol)[0] if np.isfinite(g).sum() >= 2 else math.nan
        rel = df["released_fraction"].to_numpy()
        t50 = float(t[np.argmax(rel >= 0.5)]) if np.any(rel >= 0.5) else None

        def column(name):  # rows of segments written before a column existed have NaN there
            return df[name].to_numpy(dtype=float) if name in df else np.full(len(df), np.nan)

        largest, away = column("largest_fragment_mass_fraction"), column("carried_away_fraction")
        t_dis = first_time_below(t, largest, cfg.disintegrated_below)
        t_away50 = first_time_below(t, 1.0 - away, 0.5)
        wall = self._wall()
        dem_counted = wall - counters.get("dem_wall_uncounted_s", 0.0)  # the wall time over which DEM time was counted
        results = {
            "threads": engine.threads,
            "git_commits_all_segments": self.commits,
            "scheme_revision": SCHEME_REVISION[cfg.scheme],
            "scheme_revisions_all_segments": sorted(set(self.revisions)),
            "eps0": self.eps0,
            "eps0_box": self.eps0_box,  # in the thesis's box, corners outside the tablet included (porosity_box)
            "h0_m": self.h0,
            "t_max_s": t_max,
            "t_star_max": float(normalised_time(t_max, self.d_main, self.h0)),
            "swelling_max_m": s_max,
            "stop_measure": cfg.stop_measure,  # which of the maxima the stop rule waited for
            "t_max_thickness_s": t_max_h,
            "t_star_max_thickness": float(normalised_time(t_max_h, self.d_main, self.h0)),
            "thickness_swelling_max_m": h_max,
            "holder": cfg.holder,
            "holder_z_m": self.holder_z,
            "t_max_holder_s": t_max_g,
            "t_star_max_holder": float(normalised_time(t_max_g, self.d_main, self.h0)),
            "holder_signal_max_m": float(np.nanmax(g)) if np.isfinite(g).any() else math.nan,
            "released_fraction_final": float(rel[-1]),
            "time_to_50pct_released_s": t50,
            # break-up (disintegration.bonds, docs/run_format.md): None where it did not happen in the run
            "disintegration_time_s": None if math.isnan(t_dis) else t_dis,
            "t_star_disintegration": None if math.isnan(t_dis) else float(normalised_time(t_dis, self.d_main, self.h0)),
            "disintegrated_below": cfg.disintegrated_below,
            "time_to_50pct_carried_away_s": None if math.isnan(t_away50) else t_away50,
            "largest_fragment_mass_fraction_final": float(largest[-1]),
            "carried_away_fraction_final": float(away[-1]),
            "fragments_carried_away": len(self.fragment_rows),
            "bonds_intact_fraction_final": float(column("bonds_intact_fraction")[-1]),
            "hold_force_N": self.hold_force,  # hold_rule "force" or "static" (None: the first rule, or no break-up)
            "bond_hold_force_N": self.bond_hold_force,  # the strength below which a bond breaks
            "bonds_broken_by_static_tension": int(counters.get("static_breaks", 0)),  # hold_rule "static"
            "stop_reason": stop_reason,
            "updates": counters["update"],
            "particles": {m: int((self.mat_index == k).sum()) for k, m in enumerate(self.material_names)},
            "dt_s": engine.dt,
            "dt_start_s": self.dt_start,
            "dem_mass_kg_min": self.m_num,
            "stop_min_hold_s": self.stop_min_hold,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            / 1024.0,  # of this segment's process (Linux: kB)
            "relaxations_capped": counters.get("relax_capped", 0),
            "relaxations_floored": counters.get(
                "relax_floored", 0
            ),  # ended by the force floor (macro.relaxation_converged)
            "dem_wall_s": counters.get("dem_wall_s", 0.0),  # wall_s - dem_wall_s is the driver's Python work
            # the driver's Python work by phase [s] (measure includes cells and voxels); docs/run_format.md
            "wall_by_phase_s": {
                k[5:-2]: v for k, v in sorted(counters.items()) if k.startswith("wall_") and k != "wall_before"
            },
            "dem_wall_covers_s": dem_counted,
            "diffusivity_for_t_star_m2_s": self.d_main,
            "z": cfg.z,
        }
        man = manifest(
            "disintegration",
            cfg.as_dict(),
            seeds={"compaction": self.comp_man.get("seeds")},
            dem_steps=counters["dem_steps"],
            wall_s=wall,
            commit=self.start_commit,
            extra={
                "yade_version": engine.version,
                "results": results,
                "material_names": self.material_names,
                "warnings": list(self.warnings),
                **(
                    {
                        "formulation_file": {
                            "path": str(self.formulation_file.path),
                            "sha256": dict(self.formulation_file.files),
                            "warnings": list(self.formulation_file.warnings),
                        }
                    }
                    if self.formulation_file
                    else {}
                ),
                "compaction": {
                    "path": cfg.state,
                    "formulation": cfg.formulation,
                    "dem_params": self.dem_params,
                    "luding": self.comp_man["parameters"].get("luding"),
                },
            },
        )
        publish_manifest(self.out, man)  # last, with the checksums of every output it publishes
        (self.out / "manifest.previous.json").unlink(
            missing_ok=True
        )  # an extension's earlier manifest: this one supersedes it
        if not cfg.keep_checkpoint:
            shutil.rmtree(self.out / "checkpoint", ignore_errors=True)
        self.log(
            f"done ({stop_reason}): t_max = {t_max:.3g} s, T*_max = {results['t_star_max']:.4g} (front face; "
            + (
                f"holder signal: {results['t_max_holder_s']:.3g} s, {results['t_star_max_holder']:.4g}; "
                if math.isfinite(results.get("t_star_max_holder") or math.nan)
                else ""
            )
            + f"thickness: {t_max_h:.3g} s, "
            f"{results['t_star_max_thickness']:.4g}), released {100 * results['released_fraction_final']:.1f} %, "
            + (
                f"disintegration time {t_dis:.3g} s, carried away {100 * away[-1]:.1f} %, "
                if cfg.detach == "fragments"
                else ""
            )
            + f"{counters['dem_steps']} DEM steps, {wall:.1f} s wall "
            f"({100 * counters.get('dem_wall_s', 0.0) / max(dem_counted, 1e-9):.0f} % of "
            + (f"the {dem_counted:.0f} s where DEM time was counted" if dem_counted < wall else "it")
            + " in DEM)",
            1.0,
        )
        self.log.close()


def _tablet_box(pos, rad, mask):
    p, r = pos[mask], rad[mask]
    return (p - r[:, None]).min(axis=0), (p + r[:, None]).max(axis=0)


def _tablet_cylinder(pos, rad, mask, lo, hi):
    """Axis (x, y) and radius [m] of the connected tablet: the middle of its extent ``lo``..``hi``,
    its outermost reach."""
    axis = 0.5 * (lo[:2] + hi[:2])
    p, r = pos[mask], rad[mask]
    return axis, float(np.max(np.hypot(p[:, 0] - axis[0], p[:, 1] - axis[1]) + r))
