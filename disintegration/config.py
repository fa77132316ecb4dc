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
from dataclasses import asdict, dataclass
from pathlib import Path

import params
from liquid import regressions
from measures.curves import MAX_REL_TOL
from params.schema import ParameterError
from params.schema import bad_parameter as _err
from params.schema import choice_parameter as _choice
from params.schema import flag_parameter as _flag
from params.schema import number_parameter as _num
from runfolder.manifest import load_manifest

SCHEMES = ("quasistatic", "realtime")
LIQUID_MODES = ("power_law", "model")
Z_SOURCES = ("calibrated", "regression", "given")
FW_POLICIES = ("initial", "each_update")
STOPS = ("max", "end_time")
STOP_MEASURES = ("front_face", "thickness")
WETTED_POROSITY = ("cells", "voxel")
POROSITY_BOXES = ("in_cylinder", "thesis")
RELAX_MASSES = ("equal", "scaled")
SOURCE = "readParamsFromTable / yade-batch table"

SCHEME_REVISION = {"quasistatic": 3, "realtime": 1}
"""Numerics revision of each scheme, recorded in every manifest (``results.scheme_revision``).

Bumped when the code changes what a scheme computes for the same parameters,
so benchmarks re-run instead of reusing older runs.  quasistatic 2: the DEM
time step follows the growing masses (revision 1 kept the start value).
quasistatic 3: the relaxation also ends when the mean residual force is
below ``relax_tol`` times the force floor (``relax_force_floor``).
"""

DEFAULTS = dict(
    state="runs/compact_PH101_e15",
    out="",
    liquid_mode="power_law",
    z=None,
    z_source="calibrated",
    scheme="quasistatic",
    fw_policy="initial",
    fw_thesis_rules=False,
    end_time=60.0,
    stop="max",
    stop_measure="front_face",
    stop_hold=0.5,
    stop_min_hold=None,
    stop_rel_tol=MAX_REL_TOL,
    snapshot_interval=2.0,
    snapshot_times=(),
    threads=1,
    resume=False,
    extend=False,
    keep_checkpoint=True,
    checkpoint_every=50,
    voxel_resolution=100,
    voxel_box_shrink_d50=None,
    porosity_box="in_cylinder",
    porosity_every=1,
    cells_every=None,
    wetted_porosity="cells",
    # quasistatic
    radius_step=0.01,
    radius_step_minor=0.04,
    front_step_d50=0.25,
    dt_max=0.1,
    dt_min=2.5e-4,
    relax_tol=0.04,
    relax_min_steps=20,
    relax_max_steps=5000,
    relax_chunk=25,
    relax_damping=0.5,
    relax_force_floor=0.1,
    relax_mass="scaled",
    dt_safety=0.45,
    # realtime
    rt_dt=1e-6,
    update_steps=100000,
    rt_damping=None,
    rt_density_scale=None,
    # safety
    max_speed=5.0,
    domain_margin=10.0,
    vtk=True,
)
"""Defaults of every parameter (``None``: taken from ``params/`` or the compaction run)."""


@dataclass(frozen=True)
class DisintegrationConfig:
    """All inputs of one disintegration run, SI units."""

    state: str
    state_file: str
    out: str
    formulation: str
    liquid_mode: str
    z: float | None
    z_source: str
    scheme: str
    fw_policy: str
    fw_thesis_rules: bool
    end_time: float
    stop: str
    stop_measure: str
    stop_hold: float
    stop_min_hold: float | None
    stop_rel_tol: float
    snapshot_interval: float
    snapshot_times: tuple
    threads: int
    resume: bool
    extend: bool
    keep_checkpoint: bool
    checkpoint_every: int
    voxel_resolution: int
    voxel_box_shrink_d50: float
    porosity_box: str
    porosity_every: int
    cells_every: int
    wetted_porosity: str
    radius_step: float
    radius_step_minor: float | None
    front_step_d50: float
    dt_max: float
    dt_min: float
    relax_tol: float
    relax_min_steps: int
    relax_max_steps: int
    relax_chunk: int
    relax_damping: float
    relax_force_floor: float
    relax_mass: str
    dt_safety: float
    rt_dt: float
    update_steps: int
    rt_damping: float
    rt_density_scale: float | None
    max_speed: float
    domain_margin: float
    vtk: bool

    def as_dict(self) -> dict:
        d = asdict(self)
        d["snapshot_times"] = list(self.snapshot_times)
        return d

    def halved(self, what: str) -> dict:
        """Parameters of the convergence checks: ``"step"`` halves every macro-step bound, ``"tol"`` the relaxation tolerance."""
        d = self.as_dict()
        if what == "step":
            d.update(radius_step=self.radius_step / 2, radius_step_minor=None if self.radius_step_minor is None else self.radius_step_minor / 2, front_step_d50=self.front_step_d50 / 2, dt_max=self.dt_max / 2, dt_min=self.dt_min / 2)
        elif what == "tol":
            d.update(relax_tol=self.relax_tol / 2)
        else:
            raise ValueError(f"what must be 'step' or 'tol', got {what!r}")
        return d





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
        _err("state", str(folder), "a compaction run folder with manifest.json (written by yade_scripts/compact.py)", "no manifest.json there")
    try:
        man = load_manifest(folder, required=True)
    except ValueError as exc:
        _err("state", str(folder), "a readable manifest.json", f"manifest.json is not valid JSON ({exc})")
    if man.get("kind") != "compaction":
        _err("state", str(folder), "a compaction run folder", f"manifest kind is {man.get('kind')!r}")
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
            _err("z_source", "calibrated", f"'regression' or 'given' (Table 6.4 covers {sorted(liq.z_calibrated)})", f"no calibrated z for {formulation}")
        return float(liq.z_calibrated[formulation].z)
    form = params.load_formulation(formulation)
    c = float(form.components.get("CCS", 0.0))
    if c == 0.0:
        return float(regressions.z_ph101(porosity))
    return float(regressions.z_exponent_method(porosity, float(regressions.z_ccs(c))))


def validate(raw: dict, source: str = SOURCE) -> DisintegrationConfig:
    """Check every parameter; errors are prefixed with ``disintegration parameters (source)``."""
    try:
        return _validate(raw)
    except ParameterError as exc:
        raise ParameterError(f"disintegration parameters ({source}): {exc}") from None


def _validate(raw: dict) -> DisintegrationConfig:
    unknown = set(raw) - set(DEFAULTS)
    if unknown:
        k = sorted(unknown)[0]
        _err(k, raw[k], f"parameters {sorted(DEFAULTS)}", "unknown parameter")
    p = dict(DEFAULTS)
    p.update(raw)
    if not isinstance(p["state"], (str, Path)) or not str(p["state"]):
        _err("state", p["state"], "the path of a compaction run folder", "expected a path")
    folder = Path(p["state"]).resolve()
    if not folder.is_dir():
        _err("state", str(p["state"]), "an existing compaction run folder (run yade_scripts/compact.py first)", "no such folder")
    man = compaction_manifest(folder)
    state_file = find_state_file(folder)
    if state_file is None:
        _err("state", str(p["state"]), "a folder holding state.xml / .xml.bz2 / .yade.gz", "no state file")
    formulation = man["parameters"]["formulation"]
    liquid_mode = _choice(p, "liquid_mode", LIQUID_MODES)
    liq = params.load_liquid()
    if liquid_mode == "power_law" and formulation not in liq.power_law:
        _err("liquid_mode", "power_law", f"'model' (Table 5.6 has power laws for {sorted(liq.power_law)})", f"no power law for {formulation}")
    z_source = _choice(p, "z_source", Z_SOURCES)
    z = _num(p, "z", 0.0, 10.0, lo_open=True, allow_none=True)
    if z_source == "given" and z is None:
        _err("z", None, "a number in (0, 10] when z_source = 'given'", "missing")
    if z is not None and z_source != "given":
        z_source = "given"
    if liquid_mode == "model" and z is None:
        form = params.load_formulation(formulation)
        z = z_for(formulation, z_source, form.experimental_porosity)
    scheme = _choice(p, "scheme", SCHEMES)
    dem = params.load_dem()
    rt_damping = _num(p, "rt_damping", 0.0, 0.99, allow_none=True)
    if rt_damping is None:
        rt_damping = dem.damping.swelling_model if liquid_mode == "model" else dem.damping.swelling_power_law
    shrink = _num(p, "voxel_box_shrink_d50", 0.0, 10.0, allow_none=True)
    if shrink is None:
        shrink = float(man["parameters"].get("voxel_box_shrink_d50", dem.porosity.box_shrink_d50))
    h_tab = man.get("results", {}).get("tablet_height_m")
    if h_tab:
        d50 = params.main_d50(formulation)
        if 2 * shrink * d50 >= h_tab:
            _err(
                "voxel_box_shrink_d50", shrink,
                f"a value below {h_tab / (2 * d50):.3g} for this tablet ({h_tab * 1e6:.0f} um thick, D50 = {d50 * 1e6:.0f} um)",
                "the shrunk voxel box would be empty",
            )
    cells_every = _num(p, "cells_every", 0, 1e6, integer=True, allow_none=True)
    if cells_every is None:
        cells_every = 1 if liquid_mode == "model" else 5
    if liquid_mode == "model" and cells_every != 1:
        _err("cells_every", cells_every, "1 with liquid_mode = 'model' (the front needs the pores at every update)", "inconsistent")
    snaps = p["snapshot_times"]
    if not isinstance(snaps, (list, tuple)) or not all(isinstance(t, (int, float)) and not isinstance(t, bool) and 0 <= t for t in snaps):
        _err("snapshot_times", snaps, "a list of times >= 0 [s]", "bad list")
    out = p["out"] or str(folder.parent / f"disintegrate_{formulation}_{liquid_mode}_{scheme}")
    cfg = DisintegrationConfig(
        state=str(folder),
        state_file=str(state_file),
        out=str(out),
        formulation=formulation,
        liquid_mode=liquid_mode,
        z=z,
        z_source=z_source,
        scheme=scheme,
        fw_policy=_choice(p, "fw_policy", FW_POLICIES),
        fw_thesis_rules=_flag(p, "fw_thesis_rules"),
        end_time=_num(p, "end_time", 0.0, 1e5, lo_open=True),
        stop=_choice(p, "stop", STOPS),
        stop_measure=_choice(p, "stop_measure", STOP_MEASURES),
        stop_hold=_num(p, "stop_hold", 0.0, 100.0, lo_open=True),
        stop_min_hold=_num(p, "stop_min_hold", 0.0, 1e4, allow_none=True),
        stop_rel_tol=_num(p, "stop_rel_tol", 0.0, 0.5),
        snapshot_interval=_num(p, "snapshot_interval", 0.0, 1e5),
        snapshot_times=tuple(sorted(float(t) for t in snaps)),
        threads=_num(p, "threads", 1, 64, integer=True),
        resume=_flag(p, "resume"),
        extend=_flag(p, "extend"),
        keep_checkpoint=_flag(p, "keep_checkpoint"),
        checkpoint_every=_num(p, "checkpoint_every", 1, 1e6, integer=True),
        voxel_resolution=_num(p, "voxel_resolution", 50, 1000, integer=True),
        voxel_box_shrink_d50=shrink,
        porosity_box=_choice(p, "porosity_box", POROSITY_BOXES),
        porosity_every=_num(p, "porosity_every", 0, 1e6, integer=True),
        cells_every=cells_every,
        wetted_porosity=_choice(p, "wetted_porosity", WETTED_POROSITY),
        radius_step=_num(p, "radius_step", 0.0, 0.5, lo_open=True),
        radius_step_minor=_num(p, "radius_step_minor", 0.0, 0.5, lo_open=True, allow_none=True),
        front_step_d50=_num(p, "front_step_d50", 0.0, 20.0, lo_open=True),
        dt_max=_num(p, "dt_max", 0.0, 100.0, lo_open=True),
        dt_min=_num(p, "dt_min", 0.0, 100.0, lo_open=True),
        relax_tol=_num(p, "relax_tol", 0.0, 1.0, lo_open=True),
        relax_min_steps=_num(p, "relax_min_steps", 0, 1e7, integer=True),
        relax_max_steps=_num(p, "relax_max_steps", 1, 1e8, integer=True),
        relax_chunk=_num(p, "relax_chunk", 1, 1e5, integer=True),
        relax_damping=_num(p, "relax_damping", 0.0, 0.99),
        relax_force_floor=_num(p, "relax_force_floor", 0.0, 1.0),
        relax_mass=_choice(p, "relax_mass", RELAX_MASSES),
        dt_safety=_num(p, "dt_safety", 0.0, 1.0, lo_open=True),
        rt_dt=_num(p, "rt_dt", 0.0, 1e-3, lo_open=True),
        update_steps=_num(p, "update_steps", 1, 1e9, integer=True),
        rt_damping=rt_damping,
        rt_density_scale=_num(p, "rt_density_scale", 1.0, 1e9, allow_none=True),
        max_speed=_num(p, "max_speed", 0.0, 1e3, lo_open=True),
        domain_margin=_num(p, "domain_margin", 0.5, 100.0),
        vtk=_flag(p, "vtk"),
    )
    if cfg.dt_min > cfg.dt_max:
        _err("dt_min", cfg.dt_min, f"at most dt_max = {cfg.dt_max} s", "inconsistent")
    if cfg.relax_min_steps > cfg.relax_max_steps:
        _err("relax_min_steps", cfg.relax_min_steps, f"at most relax_max_steps = {cfg.relax_max_steps}", "inconsistent")
    return cfg


RESUME_MAY_CHANGE = frozenset(
    {"out", "resume", "extend", "keep_checkpoint", "end_time", "stop", "stop_measure", "stop_hold", "stop_min_hold",
     "stop_rel_tol", "snapshot_interval", "snapshot_times", "threads", "checkpoint_every", "vtk"}
)
"""Parameters a resumed or extended run may give differently from the segments before it: how long it runs,
when it stops, what it writes and on how many threads.  Everything else defines what the run computes."""


PREDATES = {"porosity_box": "thesis"}
"""What the code did before a parameter existed: a checkpoint without the key ran with this value."""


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
        a, b = previous.get(key, PREDATES.get(key, default)), current.get(key, default)
        if key in ("state", "state_file") and a is not None and b is not None:
            a, b = str(Path(a).resolve()), str(Path(b).resolve())
        if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
            a, b = list(a), list(b)
        if a != b and not (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)):
            out.append((key, a, b))
    return out
