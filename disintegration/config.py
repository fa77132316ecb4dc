"""Validated configuration of a disintegration run (checked before YADE builds anything).

``yade_scripts/disintegrate.py`` passes its ``readParamsFromTable`` values to
:func:`validate`; a bad value raises :class:`params.ParameterError` naming the
parameter, its value and the allowed range, and nothing is simulated or
written.  The compaction run folder given as ``state`` is checked here too
(its manifest and state file must exist).

Schemes
-------
``quasistatic`` (default)
    Physical time is decoupled from DEM time.  A *macro step* advances the
    liquid front and the radii over an adaptive physical interval (at most
    ``radius_step`` relative radius change of any particle, ``front_step_d50``
    D50 of front advance, ``dt_max``); then the packing relaxes with local
    damping ``relax_damping`` until YADE's unbalanced force is below
    ``relax_tol`` (or ``relax_max_steps``).  The waiting between swelling
    increments is not simulated.  The bounds (1 % of the dry radius, a
    quarter D50 of front, 0.1 s) come from a convergence series on a
    200-sphere PH101 compact (``make bench``, ``docs/validation/schemes.md``;
    figures of its scheme-revision-3 run): with twice these bounds the
    front-face swelling after 2 s is 22.5 % higher; halving them changes it by
    3.9 % RMSE.  A radius increment must stay comparable with the elastic
    overlaps (mean contact force / k1, a fraction of a micrometre here), or
    the relaxation is violent and the swelling overshoots.  The relaxation
    tolerance of 0.04 is cheap and converged: on the same compact, halving it
    to 0.02 takes 1.33x the DEM steps for a front-face swelling curve within
    0.66 % RMSE (revision 3); an earlier series under revision 1 gave 0.01:
    1.8x the steps and 0.95 % RMSE, 0.08: 1.8 %.

    YADE's unbalanced force is relative to the mean contact force, which
    falls by orders of magnitude as a swelling tablet loosens (to 1e-4 of the
    compact's in the PH101 + 5 % and 8 % CCS validation runs); relaxations
    then ran into ``relax_max_steps`` (5,000 steps) while the swelling moved
    by 0.05 um per update.  Since scheme revision 3 a relaxation also ends
    when the mean residual force is below ``relax_tol`` x
    ``relax_force_floor`` (0.1) x the compact's mean contact force at t = 0
    (:func:`disintegration.macro.relaxation_converged`; 0 turns it off).
    Measured from the PH101 + 5 % CCS power-law validation checkpoint at
    t = 15.5 s (3,816 spheres, mean contact force 1e-4 of the compact's):
    over ten 0.1 s updates the floor ended every relaxation after 300-375
    steps, against 5,000 capped ones without it, and moved the front-face
    swelling by at most 0.006 um (of 131 um), the probe thickness by 0.08 um
    and the tablet height by 0.11 um.  The contact forces it leaves are
    larger (mean 4e-5 N against 2e-7 N, both small against the compact's
    3.2e-3 N): ``force_mean_N`` of a loosened tablet reflects the floor.
    On the 400-sphere demo tablet of the time (162 MPa, 20.7 % porosity; model front, to the maximum) the floor
    ended 104 of 220 relaxations: 1.19x fewer DEM steps, a swelling curve
    within 0.06 % RMSE and a maximum of 22.86 against 22.90 um, but T*_max
    0.0764 against 0.0798 (t_max 11.0 against 11.5 s): on a flat plateau the
    first time within ``stop_rel_tol`` of the maximum moves with 0.04 um.

    The minor materials (all but the formulation's main one: the
    disintegrant) have their own bound, ``radius_step_minor`` = 4 %.  A
    freshly wetted CCS particle grows about 20x faster, relative to its size,
    than PH101 (Eq. 5.4 at onset), so with 1 % for every particle the macro
    step shrinks to a few milliseconds while the front wets new CCS particles.
    Measured on an 800-sphere PH101 + 8 % CCS compact over 4 s of power-law
    front (``make bench-minor-step``, ``docs/validation/minor_step.csv``):
    4 % instead of 1 % needs 4x fewer updates and 2.2-2.5x less wall time (two runs of the bench) for a
    front-face swelling curve within 2.3 % RMSE and the same T*_max; halving
    every bound of the 4 % setting changes its curve by 1.2 % RMSE.

    Growth inside the relaxation (``growth_steps`` > 0): instead of jumping
    to the update's radii and relaxing, the radii go from the old to the new
    values in equal increments every ``growth_chunk`` DEM steps over
    ``growth_steps`` steps, and the relaxation follows (continuation).  A jump
    injects overlaps far larger than the compact's elastic ones; the packing
    pushes them out with overshoot, breaks adhesive contacts and ends looser
    than a slowly grown one (doubling every bound of the jump scheme raised the
    200-sphere bench's final swelling by 23 %, see ``docs/validation.md``).
    Spread over the steps, the growth per DEM step is what sets the error,
    not the growth per update.

    Speed (issue 19, ``make bench-speed-scan``, ``docs/decisions.md``): on a
    0.1-scale PH101 + 5 % CCS tablet, model front to the stop rule, bounds four
    times the defaults (``radius_step`` 0.04, ``radius_step_minor`` 0.16) need
    2.0x fewer DEM steps for curves within 1 % RMSE and T*_max within 1.5 %,
    but release 2.7 % of the spheres against 0.1 % (the jumps kick surface
    particles off), so they are an option, not the default; continuation
    (``growth_steps`` 100) with those bounds releases 0.2 % but moves T*_max
    by +4.9 %.  The baseline itself, run with a 2 % shorter DEM step, moves
    T*_max by 3.5 % (the path is chaotic).

    The masses DEM integrates during relaxation are numerical (only the
    relaxed state is used).  ``relax_mass = "scaled"`` (default) keeps the
    thesis's per-particle ``3/(4 r)`` density scaling, grown by ``f^3``;
    ``"equal"`` gives every sphere the smallest of those masses, ``m_num``,
    and the inertia ``0.4 m_num r^2`` of its current radius.  The time step
    is ``dt_safety sqrt(m_num/kp)`` either way, recomputed after every radius
    update from the current smallest DEM mass (scheme revision 2; before, it
    was fixed by the masses at the start of each process, so a resumed run
    took larger steps than an uninterrupted one); ``dt_safety`` = 0.45 (was
    0.3; 0.5 was stable in trials with up to 15 contacts per sphere).
    Measured on the 200-sphere bench compact (``make bench``, revision 3):
    dt_safety 0.45 needs 1.47x fewer DEM steps than 0.3 for a swelling curve
    within 0.52 % RMSE; ``"equal"`` needs another 1.14x fewer but moves the
    curve by 3.0 % RMSE (final swelling 5 % higher) and leaves its own
    half-step check at 4.9 %, at the edge of the 5 % criterion, so it is an
    option, not the default.
``realtime``
    The thesis's scheme (Appendix A.2.1/A.2.2): DEM step ``rt_dt`` = 1e-6 s is
    physical time, radii are updated every ``update_steps`` steps (1e5 =
    0.1 s in the thesis, Fig. 5.3 also 1e4 and 5e4), particle masses scaled by
    ``3 / (4 r)`` and inertia by ``15 / (16 r)`` (r in metres, about 2e4 for
    PH101) unless ``rt_density_scale`` gives one explicit factor.

Porosity
--------
The voxel porosities (``eps0``, ``porosity_voxel_tablet``, ``porosity_voxel_wetted``) are measured
with YADE's ``voxelPorosity`` in the thesis's box: the connected tablet's extent shrunk by
``voxel_box_shrink_d50`` D50.  A square box reaches outside the cylindrical tablet in its corners,
and that empty space counts as pore: 5.6 % of the box at thesis scale (1 mm radius, 2 D50), 11 % for
the 0.4 mm demo tablet (0.5 D50).  ``porosity_box = "in_cylinder"`` (default) removes it,
``(eps_box - f) / (1 - f)`` with ``f`` the box's share outside the tablet's radius
(:func:`measures.voxels.box_outside_fraction`); ``"thesis"`` keeps the box value, as the thesis's
script did (and as every run before this parameter).  The model front uses ``eps0``.  Measured on
the PH101 15 % compacts: 17.2 % in the box against 12.2 % inside the cylinder at thesis scale,
12.5 against 12.1 % at 0.33 scale; the demo tablet 22.2 against 14.4 % in the driver's box
(its core, a small central box, 11.0 %).  The manifest keeps the box value as ``eps0_box``.

Sample holder
-------------
``holder = "front"`` or ``"back"`` puts a rigid plane (a YADE ``Wall``) against that face of the tablet
at the start, touching its outermost sphere; ``"none"`` (default) leaves the tablet floating free, as
the thesis's DEM did.  In the flow cell of section 5.2.2 the TPI measures the back face of a tablet held
in a sample holder; "the front face swelling lifts the tablet off the sample holder", so the holder
touches the wetted front face and the signal is the back face's displacement away from it
(``"front"``).  ``"back"`` (a holder under the dry back face, as the decomposition issue words it)
gives the front face's rise instead.  The measure is ``holder_signal_m`` in the time series: the
displacement of the probes of the face opposite the holder, away from it; with the holder's face
pressed against the plane, it is the thickness change.  Sphere-wall contacts of YADE's Luding law are
linear springs of stiffness ``kp`` with friction and no adhesion or plasticity
(``../shared/yade-notes.md``): the holder supports the tablet and never bonds to it.  The wall takes
the compact's tooling material (the main material's contact parameters).  ``stop_measure = "holder"``
stops on the holder signal.

Break-up (opt-in)
-----------------
``wet_bonds = 1`` turns on the wet-bond model of :mod:`disintegration.bonds`: the compaction's
bonds weaken once wetted (their Luding adhesion ``kc`` relaxes to ``wet_bond_factor`` of its dry
value with the time constant ``wet_bond_time``), contacts made during the disintegration do not
stick, and a broken bond stays broken.  Both numbers are assumed (the thesis measured no wet bond
strength): see the break-up study in ``docs/validation.md``.  ``detach = "fragments"`` (the default
with the model) carries every fragment no longer held to the largest one away: its spheres are parked
apart outside the domain, frozen at the size they left with, and recorded in ``fragments.csv``.
``hold_rule`` says what holds and what breaks (:func:`disintegration.bonds.holding_pairs`):
``"force"`` (the default in real time) - a bond holds while its Luding tensile strength is at least ``hold_force``,
and breaks once it is not; a contact holds while it carries ``hold_force`` in compression; the DEM
uses the weakened ``kc``, and a pair pulled apart breaks by Luding's own law.  ``"static"`` (the
quasi-static default: the one rule whose time holds in the macro step, see the break-up section) - intact
bonds keep their dry ``kc`` in the DEM and break where the *relaxed* packing pulls on them harder
than their wet strength, the breaks cascading through further relaxations within the update, or
where their wet strength falls below the drag (``hold_force`` if given): that threshold is physics,
so it does not move with the relaxation's tolerance; ``hold_force_fraction`` only bounds which
compressive contacts hold.
``"pressed"`` - the model's first rule (any adhesion left, or an overlap above the plastic one,
holds).  ``hold_force`` defaults to the larger of the Stokes drag of the liquid at ``flow_speed``
(the pharmacopoeia basket, 55 mm/s) on a D50 sphere and ``hold_force_fraction`` (0.004, assumed) of the
compact's mean contact force: the default relaxation's force resolution (``relax_tol x relax_force_floor``),
fixed so that the threshold does not move with the tolerance; a ``relax_tol`` whose resolution exceeds it is
refused.  The disintegration time is
the first time the largest fragment holds less than ``disintegrated_below`` (10 %) of the dry mass,
the "no firm core" end point; ``stop = "disintegrated"`` ends the run there.  With ``wet_bonds = 0``
and ``detach = "none"`` (the default) nothing of this runs and every result is as before; the break-up
columns are measured either way.

Stopping, resuming, extending
-----------------------------
``stop = "max"`` ends a run once the swelling maximum has passed
(:class:`disintegration.macro.StopRule`); ``stop_measure`` says which
swelling: ``"front_face"`` (default, the thesis's DEM measure: the mean
displacement of the front-face probes) or ``"thickness"`` (the change of the
distance between the front- and back-face probes, which does not depend on
where the free-floating tablet sits; ``thickness_swelling_m`` in the time
series).  The manifest gives the maximum of both, whichever stopped the run.
``resume = 1`` continues an interrupted run from its newest checkpoint; the
finished run keeps its last checkpoint (``keep_checkpoint``), and
``extend = 1`` continues a finished run from it with a later ``end_time`` or
another stop (its manifest becomes ``manifest.previous.json`` until the
extended run finishes).  Either way only the parameters in
:data:`RESUME_MAY_CHANGE` may differ from the earlier segments'
(:func:`resume_conflicts`); anything else is refused before YADE starts.
"""

from __future__ import annotations

import math
from dataclasses import asdict, make_dataclass
from pathlib import Path

import params
from liquid import regressions
from measures.curves import MAX_REL_TOL
from params.schema import Declaration, Param, ParameterError
from params.schema import bad_parameter as _err
from runfolder.manifest import load_manifest, manifest_problem

SCHEMES = ("quasistatic", "realtime")
LIQUID_MODES = ("power_law", "model")
Z_SOURCES = ("calibrated", "regression", "given")
FW_POLICIES = ("initial", "each_update")
STOPS = ("max", "end_time", "disintegrated")
DETACH = ("none", "fragments")
HOLD_RULES = ("force", "pressed", "static")
BASKET_SPEED = 0.055
"""Mean speed [m/s] of the basket of the pharmacopoeia disintegration test through its liquid: 29-32 cycles
per minute over a 53-57 mm stroke (USP <701>, Ph. Eur. 2.9.1), up and down: 2 x 55 mm x 30 / 60 s."""
STOP_MEASURES = ("front_face", "thickness", "holder")
HOLDERS = ("none", "front", "back")
WETTED_POROSITY = ("cells", "voxel")
POROSITY_BOXES = ("in_cylinder", "thesis")
RELAX_MASSES = ("equal", "scaled")
RELAX_PREDICTORS = ("none", "linear", "linear_shear")
SOURCE = "readParamsFromTable / yade-batch table"

SCHEME_REVISION = {"quasistatic": 3, "realtime": 1}
"""Numerics revision of each scheme, recorded in every manifest (``results.scheme_revision``).

Bumped when the code changes what a scheme computes for the same parameters,
so benchmarks re-run instead of reusing older runs.  quasistatic 2: the DEM
time step follows the growing masses (revision 1 kept the start value).
quasistatic 3: the relaxation also ends when the mean residual force is
below ``relax_tol`` times the force floor (``relax_force_floor``).
"""

N, INT, C, F, V = "number", "integer", "choice", "flag", "value"
PARAMETERS = Declaration(
    state=Param("runs/compact_PH101_e15", "path", doc="compaction run folder to reload (manifest and state file)"),
    out=Param("", "path", doc="run folder (default: disintegrate_<formulation>_<liquid_mode>_<scheme> beside state)"),
    liquid_mode=Param("power_law", C, choices=LIQUID_MODES, doc="front: Table 5.6 power law, or the chapter-6 model"),
    z=Param(
        None,
        N,
        0.0,
        10.0,
        lo_open=True,
        doc="Carman-Kozeny factor of the model front (given: implies z_source = 'given')",
    ),
    z_source=Param(
        "calibrated",
        C,
        choices=Z_SOURCES,
        doc="z from Table 6.4 (or the formulation file), the section 6.3.1 regressions, or given",
    ),
    scheme=Param(
        "quasistatic", C, choices=SCHEMES, doc="quasi-static macro steps with relaxation, or the thesis's real time"
    ),
    fw_policy=Param(
        "initial", C, choices=FW_POLICIES, doc="f_w (Eq. 5.6) from the compact, or recomputed every update"
    ),
    fw_thesis_rules=Param(False, F, doc="f_w with the appendix script's rules instead of the plain cap-area rule"),
    end_time=Param(60.0, N, 0.0, 1e5, lo_open=True, unit="s", doc="physical time at which the run ends at the latest"),
    stop=Param(
        "max",
        C,
        choices=STOPS,
        doc="end once the swelling maximum has passed, at end_time, or once disintegrated (largest fragment below "
        "disintegrated_below)",
    ),
    stop_measure=Param(
        "front_face", C, choices=STOP_MEASURES, doc="swelling the stop rule follows (holder: needs a holder)"
    ),
    holder=Param(
        "none", C, choices=HOLDERS, doc="rigid sample holder (a wall) against the front or back face, or none"
    ),
    stop_hold=Param(0.5, N, 0.0, 100.0, lo_open=True, doc="wait after the maximum, relative to t_max"),
    stop_min_hold=Param(
        None, N, 0.0, 1e4, unit="s", doc="wait after the maximum at least (default: one swelling time)"
    ),
    stop_rel_tol=Param(MAX_REL_TOL, N, 0.0, 0.5, doc="relative tolerance of the swelling maximum"),
    snapshot_interval=Param(
        2.0, N, 0.0, 1e5, unit="s", doc="snapshot every this physical time (0: only first and last)"
    ),
    snapshot_times=Param((), V, unit="s", doc="extra snapshot times"),
    threads=Param(1, INT, 1, 64, doc="threads YADE runs on (fixed at start-up: yade -j)"),
    resume=Param(False, F, doc="continue an interrupted run from its newest checkpoint"),
    extend=Param(False, F, doc="continue a finished run from its kept checkpoint"),
    overwrite=Param(False, F, doc="replace a finished run in out (moved aside to <out>.replaced-<UTC time> first)"),
    keep_checkpoint=Param(True, F, doc="keep the last checkpoint of a finished run (so that it can be extended)"),
    checkpoint_every=Param(50, INT, 1, 1e6, doc="checkpoint every this many updates"),
    checkpoint_every_s=Param(
        300.0,
        N,
        0.0,
        1e6,
        unit="s",
        doc="checkpoint also once this much wall time has passed since the last (0: by updates only)",
    ),
    voxel_resolution=Param(100, INT, 50, 1000, doc="voxelPorosity resolution"),
    voxel_box_shrink_d50=Param(
        None, N, 0.0, 10.0, doc="voxel box shrink per face, in main-material D50 (default: the compact's)"
    ),
    porosity_box=Param(
        "in_cylinder", C, choices=POROSITY_BOXES, doc="voxel porosity inside the tablet, or in the thesis's box"
    ),
    porosity_every=Param(1, INT, 0, 1e6, doc="voxel porosity every this many updates (0: never)"),
    cells_every=Param(
        None, INT, 0, 1e6, doc="pore cells every this many updates (default: 1 with the model front, else 5)"
    ),
    wetted_porosity=Param(
        "cells", C, choices=WETTED_POROSITY, doc="porosity of the wetted part from the pore cells or voxels"
    ),
    radius_step=Param(
        0.01, N, 0.0, 0.5, lo_open=True, doc="macro-step bound: relative radius change of a main-material particle"
    ),
    radius_step_minor=Param(
        0.04,
        N,
        0.0,
        0.5,
        lo_open=True,
        allow_none=True,
        doc="macro-step bound of the minor materials (None: radius_step)",
    ),
    front_step_d50=Param(0.25, N, 0.0, 20.0, lo_open=True, doc="macro-step bound: front advance, in main-material D50"),
    dt_max=Param(0.1, N, 0.0, 100.0, lo_open=True, unit="s", doc="macro-step bound: physical time"),
    dt_min=Param(2.5e-4, N, 0.0, 100.0, lo_open=True, unit="s", doc="shortest macro step"),
    growth_steps=Param(
        0,
        INT,
        0,
        1e7,
        doc="quasi-static: DEM steps over which an update's radius growth is spread before the relaxation (0: at once)",
    ),
    growth_chunk=Param(25, INT, 1, 1e5, doc="quasi-static: DEM steps between the radius increments of the growth"),
    relax_tol=Param(0.04, N, 0.0, 1.0, lo_open=True, doc="relaxation ends below this unbalanced force"),
    relax_min_steps=Param(20, INT, 0, 1e7, doc="DEM steps of a relaxation at least"),
    relax_max_steps=Param(5000, INT, 1, 1e8, doc="DEM steps of a relaxation at most"),
    relax_chunk=Param(25, INT, 1, 1e5, doc="DEM steps between the relaxation's convergence tests"),
    relax_damping=Param(0.5, N, 0.0, 0.99, doc="local damping of the relaxation"),
    relax_force_floor=Param(
        0.1, N, 0.0, 1.0, doc="force floor of the relaxation, relative to the compact's mean contact force"
    ),
    relax_mass=Param("scaled", C, choices=RELAX_MASSES, doc="numerical masses of the relaxation"),
    relax_predictor=Param(
        "none",
        C,
        choices=RELAX_PREDICTORS,
        doc="quasi-static: move the spheres by one linear solve of the contact network before each relaxation "
        "(disintegration.predictor; an option under measurement, issue 19)",
    ),
    dt_safety=Param(0.45, N, 0.0, 1.0, lo_open=True, doc="DEM step as a fraction of sqrt(m_min / kp)"),
    rt_dt=Param(1e-6, N, 0.0, 1e-3, lo_open=True, unit="s", doc="real-time scheme: DEM step (physical time)"),
    update_steps=Param(100000, INT, 1, 1e9, doc="real-time scheme: DEM steps between radius updates"),
    rt_damping=Param(None, N, 0.0, 0.99, doc="real-time scheme: local damping (default: Table 5.5 / 5.7 by front)"),
    rt_density_scale=Param(None, N, 1.0, 1e9, doc="real-time scheme: one density factor instead of 3 / (4 r)"),
    max_speed=Param(
        5.0, N, 0.0, 1e3, lo_open=True, unit="m/s", doc="a faster particle stops the run (exploding packing)"
    ),
    domain_margin=Param(10.0, N, 0.5, 100.0, doc="domain around the tablet, in tablet sizes"),
    vtk=Param(True, F, doc="write VTK files of the snapshots"),
    wet_bonds=Param(False, F, doc="wet-bond model: wetted compaction bonds weaken and break for good (Break-up)"),
    wet_bond_factor=Param(
        0.0, N, 0.0, 1.0, doc="wet-bond model: adhesion of a fully wetted bond over its dry value (assumed, see study)"
    ),
    wet_bond_time=Param(
        1.0, N, 0.0, 1e4, unit="s", doc="wet-bond model: time constant of the weakening (assumed, see study)"
    ),
    detach=Param(
        None,
        C,
        choices=DETACH,
        doc="fragments no longer held to the largest one are carried away (default: 'fragments' with wet_bonds)",
    ),
    hold_rule=Param(
        None,
        C,
        choices=HOLD_RULES,
        doc="what holds a fragment to the tablet and breaks a bond (default with wet_bonds: 'static', 'force' in real "
        "time; 'pressed' is the "
        "first rule; 'static': bonds keep their dry law and break where the relaxed packing's tension exceeds "
        "their wet strength)",
    ),
    break_cascade_max=Param(
        50, INT, 1, 10000, doc="hold_rule 'static': relaxations after breaks within one update at most"
    ),
    hold_force=Param(
        None,
        N,
        0.0,
        1.0,
        unit="N",
        doc="hold_rule 'force': force a contact must carry (default: the flow's drag on a D50 sphere, or "
        "hold_force_fraction of the compact's mean contact force where larger)",
    ),
    hold_force_fraction=Param(
        0.004,
        N,
        0.0,
        1.0,
        lo_open=True,
        doc="hold_rule 'force'/'static': a compressive contact holds only above this fraction of the compact's mean "
        "contact force (where larger than the drag); assumed: the default relaxation's force resolution, fixed so "
        "that it does not move with relax_tol",
    ),
    flow_speed=Param(
        BASKET_SPEED,
        N,
        0.0,
        10.0,
        unit="m/s",
        doc="hold_rule 'force': speed of the liquid past the tablet for the drag (default: the pharmacopoeia basket)",
    ),
    disintegrated_below=Param(
        0.1,
        N,
        0.0,
        1.0,
        lo_open=True,
        hi_open=True,
        doc="disintegration time: the largest fragment's mass fraction falls below this",
    ),
)
"""Every parameter of a disintegration run, declared once (``None`` defaults: taken from ``params/``
or the compaction run)."""

DEFAULTS = PARAMETERS.defaults
"""Defaults of every parameter (what ``readParamsFromTable`` is given)."""


def _as_dict(self) -> dict:
    d = asdict(self)
    d["snapshot_times"] = list(self.snapshot_times)
    return d


def _halved(self, what: str) -> dict:
    """Parameters of the convergence checks: ``"step"`` halves every macro-step bound,
    ``"tol"`` the relaxation tolerance."""
    d = self.as_dict()
    if what == "step":
        minor = None if self.radius_step_minor is None else self.radius_step_minor / 2
        d.update(
            radius_step=self.radius_step / 2,
            radius_step_minor=minor,
            front_step_d50=self.front_step_d50 / 2,
            dt_max=self.dt_max / 2,
            dt_min=self.dt_min / 2,
        )
    elif what == "tol":
        d.update(relax_tol=self.relax_tol / 2)
    else:
        raise ValueError(f"what must be 'step' or 'tol', got {what!r}")
    return d


DisintegrationConfig = make_dataclass(
    "DisintegrationConfig",
    [("state_file", str), ("formulation", str)]
    + PARAMETERS.fields({"snapshot_times": tuple, "state": str, "out": str}),
    frozen=True,
    namespace={
        "as_dict": _as_dict,
        "halved": _halved,
        "__doc__": "All inputs of one disintegration run, SI units: :data:`PARAMETERS`, "
        "the compact's state file and formulation.",
    },
)
DisintegrationConfig.__module__ = __name__


def find_state_file(folder: Path) -> Path | None:
    """The compaction state in ``folder`` (``state.xml``, ``.xml.bz2``, ``.yade.gz``, ``.yade``), or None."""
    for name in ("state.xml", "state.xml.bz2", "state.xml.gz", "state.yade.gz", "state.yade"):
        if (folder / name).is_file():
            return folder / name
    return None


def compaction_manifest(folder) -> dict:
    """The manifest of a compaction run folder (raises ParameterError if missing or not a compaction)."""
    folder = Path(folder)
    man_path = folder / "manifest.json"
    if not man_path.is_file():
        _err(
            "state",
            str(folder),
            "a compaction run folder with manifest.json (written by yade_scripts/compact.py)",
            "no manifest.json there",
        )
    try:
        man = load_manifest(folder, required=True)
    except ValueError as exc:
        _err("state", str(folder), "a readable manifest.json", f"manifest.json is not valid JSON ({exc})")
    if man.get("kind") != "compaction":
        _err("state", str(folder), "a compaction run folder", f"manifest kind is {man.get('kind')!r}")
    if not isinstance(man.get("parameters"), dict) or "formulation" not in man["parameters"]:
        _err("state", str(folder), "a compaction manifest with its parameters", "manifest.json has no parameters")
    problem = manifest_problem(folder, man)
    if problem:
        _err("state", str(folder), "a complete compaction run (its files as its manifest names them)", problem)
    return man


def z_for(formulation: str, z_source: str, porosity: float) -> float:
    """Carman-Kozeny correction factor ``z`` [-] for a formulation.

    ``calibrated``: Table 6.4.  ``regression``: section 6.3.1 - ``z = 1.2293
    eps^2.5896`` for pure PH101, and for PH101/CCS the exponent method of
    Table 6.5 anchored at ``z_CCS(c) = 0.0097 - 0.0781 c`` at 15 % porosity.
    """
    liq = params.load_liquid()
    if z_source == "calibrated":
        if formulation not in liq.z_calibrated:
            _err(
                "z_source",
                "calibrated",
                f"'regression' or 'given' (Table 6.4 covers {sorted(liq.z_calibrated)})",
                f"no calibrated z for {formulation}",
            )
        return float(liq.z_calibrated[formulation].z)
    form = params.load_formulation(formulation)
    covered = {"PH101", "CCS"}  # section 6.3.1 regresses z on porosity for PH101 and on c_CCS for PH101/CCS
    if not set(form.components) <= covered:
        _err(
            "z_source",
            "regression",
            f"'given' (z = ...), or z in the formulation file; the section 6.3.1 regressions cover PH101 and "
            f"PH101/CCS tablets, not {'/'.join(sorted(set(form.components) - covered))}",
            f"no z regression for {formulation}",
        )
    c = float(form.components.get("CCS", 0.0))
    if c == 0.0:
        return float(regressions.z_ph101(porosity))
    return float(regressions.z_exponent_method(porosity, float(regressions.z_ccs(c))))


def z_regression_warnings(formulation: str, porosity: float) -> list[str]:
    """What a user should know of a ``z`` from the section 6.3.1 regressions (``z_source = "regression"``): that it
    is a regression, not a calibration on the formulation's own penetration curve, and where it is extrapolated
    beyond the porosities and CCS contents of the Table 6.4 tablets it was fitted on.

    Parameters
    ----------
    formulation : str
        Formulation name (library or the active formulation file).
    porosity : float
        Initial porosity [-] the regression is evaluated at.
    """
    liq = params.load_liquid()
    fitted = [params.load_formulation(n) for n in liq.z_calibrated if n.startswith("PH101")]
    eps = [f.experimental_porosity for f in fitted if set(f.components) == {"PH101"}]
    ccs = [float(f.components["CCS"]) for f in fitted if "CCS" in f.components]
    c = float(params.load_formulation(formulation).components.get("CCS", 0.0))
    out = [f"{formulation}: z from the section 6.3.1 regression, not calibrated on its own penetration curve"]
    if eps and not min(eps) <= porosity <= max(eps):
        out.append(
            f"{formulation}: z regression extrapolated to porosity {100 * porosity:.1f} % "
            f"(fitted on {100 * min(eps):.0f}-{100 * max(eps):.0f} %)"
        )
    if c > 0 and ccs and not min(ccs) <= c <= max(ccs):
        out.append(
            f"{formulation}: z regression extrapolated to {100 * c:g} % CCS (fitted on "
            f"{100 * min(ccs):g}-{100 * max(ccs):g} %)"
        )
    return out


def validate(raw: dict, source: str = SOURCE) -> DisintegrationConfig:
    """Check every parameter; errors are prefixed with ``disintegration parameters (source)``."""
    try:
        return _validate(raw)
    except ParameterError as exc:
        raise ParameterError(f"disintegration parameters ({source}): {exc}") from None


def _validate(raw: dict) -> DisintegrationConfig:
    p = PARAMETERS.check(raw)
    if not isinstance(p["state"], (str, Path)) or not str(p["state"]):
        _err("state", p["state"], "the path of a compaction run folder", "expected a path")
    folder = Path(p["state"]).resolve()
    if not folder.is_dir():
        _err(
            "state",
            str(p["state"]),
            "an existing compaction run folder (run yade_scripts/compact.py first)",
            "no such folder",
        )
    man = compaction_manifest(folder)
    state_file = find_state_file(folder)
    if state_file is None:
        _err("state", str(p["state"]), "a folder holding state.xml / .xml.bz2 / .yade.gz", "no state file")
    ff = man.get("formulation_file")
    if ff:  # the compact's own formulation file, unchanged since (its materials, DEM and liquid data)
        try:
            params.use_formulation_file(ff["path"], expect=ff["sha256"])
        except ParameterError as exc:
            _err("state", str(p["state"]), "a compact whose formulation file is still there, unchanged", str(exc))
    formulation = man["parameters"]["formulation"]
    liquid_mode = p["liquid_mode"]
    liq = params.load_liquid()
    if liquid_mode == "power_law" and formulation not in liq.power_law:
        _err(
            "liquid_mode",
            "power_law",
            f"'model' (Table 5.6 has power laws for {sorted(liq.power_law)})",
            f"no power law for {formulation}",
        )
    z, z_source = p["z"], p["z_source"]
    if z_source == "given" and z is None:
        _err("z", None, "a number in (0, 10] when z_source = 'given'", "missing")
    if z is not None and z_source != "given":
        z_source = "given"
    if liquid_mode == "model" and z is None:
        form = params.load_formulation(formulation)
        z = z_for(formulation, z_source, form.experimental_porosity)
    dem = params.load_dem()
    rt_damping = p["rt_damping"]
    if rt_damping is None:
        rt_damping = dem.damping.swelling_model if liquid_mode == "model" else dem.damping.swelling_power_law
    shrink = p["voxel_box_shrink_d50"]
    if shrink is None:
        shrink = float(man["parameters"].get("voxel_box_shrink_d50", dem.porosity.box_shrink_d50))
    h_tab = man.get("results", {}).get("tablet_height_m")
    if h_tab:
        d50 = params.main_d50(formulation)
        if 2 * shrink * d50 >= h_tab:
            _err(
                "voxel_box_shrink_d50",
                shrink,
                f"a value below {h_tab / (2 * d50):.3g} for this tablet "
                f"({h_tab * 1e6:.0f} um thick, D50 = {d50 * 1e6:.0f} um)",
                "the shrunk voxel box would be empty",
            )
    cells_every = p["cells_every"]
    if cells_every is None:
        cells_every = 1 if liquid_mode == "model" else 5
    if liquid_mode == "model" and cells_every != 1:
        _err(
            "cells_every",
            cells_every,
            "1 with liquid_mode = 'model' (the front needs the pores at every update)",
            "inconsistent",
        )
    if p["relax_predictor"] != "none" and (p["holder"] != "none" or p["scheme"] != "quasistatic"):
        _err(
            "relax_predictor",
            p["relax_predictor"],
            "'none' with a sample holder or the real-time scheme (the predictor's network has sphere-sphere "
            "contacts only, and the real-time scheme does not relax)",
            f"holder = {p['holder']!r}, scheme = {p['scheme']!r}",
        )
    snaps = p["snapshot_times"]
    if not isinstance(snaps, (list, tuple)) or not all(
        isinstance(t, (int, float)) and not isinstance(t, bool) and 0 <= t for t in snaps
    ):
        _err("snapshot_times", snaps, "a list of times >= 0 [s]", "bad list")
    out = p["out"] or str(folder.parent / f"disintegrate_{formulation}_{liquid_mode}_{p['scheme']}")
    cfg = DisintegrationConfig(
        **{
            **p,
            "state": str(folder),
            "state_file": str(state_file),
            "out": str(out),
            "formulation": formulation,
            "z": z,
            "z_source": z_source,
            "rt_damping": rt_damping,
            "voxel_box_shrink_d50": shrink,
            "cells_every": cells_every,
            "snapshot_times": tuple(sorted(float(t) for t in snaps)),
            "detach": p["detach"] if p["detach"] is not None else ("fragments" if p["wet_bonds"] else "none"),
            "hold_rule": p["hold_rule"]
            if p["hold_rule"] is not None or not (p["wet_bonds"] or p["detach"] == "fragments")
            else ("static" if p["scheme"] == "quasistatic" else "force"),
        }
    )
    if cfg.dt_min > cfg.dt_max:
        _err("dt_min", cfg.dt_min, f"at most dt_max = {cfg.dt_max} s", "inconsistent")
    if cfg.relax_min_steps > cfg.relax_max_steps:
        _err("relax_min_steps", cfg.relax_min_steps, f"at most relax_max_steps = {cfg.relax_max_steps}", "inconsistent")
    if cfg.stop_measure == "holder" and cfg.holder == "none":
        _err(
            "stop_measure",
            "holder",
            "'front_face' or 'thickness' without a holder (or give holder = 'front' / 'back')",
            "no holder to measure against",
        )
    if cfg.hold_rule == "static" and cfg.scheme != "quasistatic":
        _err(
            "hold_rule",
            "static",
            "'force' or 'pressed' with scheme = 'realtime'",
            "the static rule breaks bonds on relaxed packings, which only the quasi-static scheme has",
        )
    resolution = cfg.relax_tol * cfg.relax_force_floor
    if (
        cfg.hold_rule in ("force", "static")
        and cfg.hold_force is None
        and resolution > cfg.hold_force_fraction * (1 + 1e-9)
    ):
        _err(
            "hold_force_fraction",
            cfg.hold_force_fraction,
            f"at least the relaxation's force resolution relax_tol x relax_force_floor = {resolution:g} (or a "
            "smaller relax_tol)",
            "a hold threshold below what the relaxation resolves would be set by the relaxation's residual",
        )
    if cfg.stop == "disintegrated" and cfg.detach == "none":
        _err(
            "stop",
            "disintegrated",
            "'max' or 'end_time' with detach = 'none' (or detach = 'fragments', which wet_bonds = 1 implies)",
            "a tablet whose fragments are not carried away is never measured as disintegrated",
        )
    return cfg


RESUME_MAY_CHANGE = frozenset(
    {
        "out",
        "resume",
        "extend",
        "overwrite",
        "keep_checkpoint",
        "end_time",
        "stop",
        "stop_measure",
        "stop_hold",
        "stop_min_hold",
        "stop_rel_tol",
        "snapshot_interval",
        "snapshot_times",
        "threads",
        "checkpoint_every",
        "checkpoint_every_s",
        "vtk",
    }
)
"""Parameters a resumed or extended run may give differently from the segments before it: how long it runs,
when it stops, what it writes and on how many threads.  Everything else defines what the run computes."""


PREDATES = {
    "relax_predictor": "none",
    "porosity_box": "thesis",
    "growth_steps": 0,
    "growth_chunk": 25,
    "detach": "none",
    # the wet-bond model's first rule; without the model no rule applies
    "hold_rule": lambda previous: "pressed" if previous.get("detach") == "fragments" else None,
    # the hold threshold followed the relaxation's force resolution before it was a parameter of its own
    "hold_force_fraction": lambda previous: previous.get("relax_tol", 0.04) * previous.get("relax_force_floor", 0.1),
}
"""What the code did before a parameter existed: a checkpoint without the key ran with this value (a callable
gets the checkpoint's parameters)."""


def resume_conflicts(previous: dict, current: dict) -> list[tuple[str, object, object]]:
    """Parameters of ``current`` that differ from the ``previous`` segments' and may not (:data:`RESUME_MAY_CHANGE`).

    ``state`` and ``state_file`` compare as resolved paths; a key missing on one side (a parameter added
    to the code since the checkpoint was written) takes what the code did before it existed
    (:data:`PREDATES`) or its default.

    Returns
    -------
    list of (key, previous value, current value)
    """
    out = []
    for key in sorted((set(previous) | set(current)) - RESUME_MAY_CHANGE):
        default = DEFAULTS.get(key)
        before = PREDATES.get(key, default)
        a, b = previous.get(key, before(previous) if callable(before) else before), current.get(key, default)
        if key in ("state", "state_file") and a is not None and b is not None:
            a, b = str(Path(a).resolve()), str(Path(b).resolve())
        if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
            a, b = list(a), list(b)
        if a != b and not (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)):
            out.append((key, a, b))
    return out
