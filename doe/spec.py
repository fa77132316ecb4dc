"""Design-of-experiments specification: a TOML file -> a validated, immutable :class:`DoESpec`.

A spec names the factors and their levels (initial porosity ``eps0`` and CCS
content ``c_ccs`` of Table 6.3, optionally ``scheme`` and ``seed``), the
tablet scale, how the compaction pressure is found for a target porosity
(:mod:`doe.pressure`), where ``z`` comes from (:mod:`doe.zfactor`) and the
parameters passed on to ``yade_scripts/compact.py`` and
``yade_scripts/disintegrate.py``.  Keys carry their unit in the name
(``eps0_pct``, ``die_radius_mm``, ``end_time_s`` ...).  Example
(``params/doe/tiny.toml``)::

    [doe]
    name = "tiny"
    description = "2 x 2 DoE of 200-sphere tablets"
    source = "CI"

    [factors]
    eps0_pct = [15, 22]
    c_ccs_pct = [0, 5]

    [tablet]
    particles = 200
    die_radius_mm = 0.25

    [pressure]
    method = "search"
    prior = "params/doe/tiny_prior.csv"

    [disintegration]
    end_time = 0.5

Everything is checked by :func:`load_spec` before anything runs; an error is a
:class:`params.ParameterError` naming the file, the key, the value and what is
allowed.  Relative paths in the spec are resolved against the project root.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from params.schema import ParameterError, Range, fail
from runfolder.files import PROJECT_ROOT

from .points import expand, formulation_for

DOE_DIR = PROJECT_ROOT / "params" / "doe"

FACTORS = ("eps0_pct", "c_ccs_pct", "disintegrant", "disintegrant_pct", "fraction_pct", "scheme", "seed")
"""Factors a DoE may vary (the first two are required)."""
SCHEMES = ("quasistatic", "realtime")
PRESSURE_METHODS = ("search", "relation")
POROSITY_MEASURES = ("voxel", "voxel_in_cylinder")
Z_SOURCES = ("auto", "calibrated", "regression", "given")
LIQUID_MODES = ("power_law", "model")
STAGES = ("compaction", "disintegration")

# parameters the sweep sets itself for every job; a spec may not override them
COMPACTION_OWNED = {"formulation", "out", "pressure", "n_particles", "die_radius", "scale", "seed", "threads"}
DISINTEGRATION_OWNED = {"state", "out", "z", "z_source", "threads", "resume", "extend"}
# disintegrate.py parameters known when this was written (checked against the script's own
# validator when the `disintegration` package provides one, see _check_disintegration)
DISINTEGRATION_KNOWN = {"liquid_mode", "scheme", "fw_policy", "end_time", "stop", "snapshot_interval"}


@dataclass(frozen=True)
class DoESpec:
    """A validated DoE, SI units and fractions (not percent).

    Attributes
    ----------
    name, description, source : str
        Identification; ``name`` names tables and folders.
    path : Path
        The spec file.
    factors : Mapping[str, tuple]
        Levels per factor: ``eps0`` and ``c_ccs`` as fractions [-], ``scheme`` (str), ``seed`` (int).
    particles : int or None
        Total spheres per tablet (split between materials in the Table 5.4 ratio), or ``None`` to use ``scale``.
    scale : float
        Fraction of the thesis particle counts (Table 5.4 rule at each point's ``eps0``) [-].
    die_radius : float or None
        Die radius [m] (``None``: ``1 mm * sqrt(scale)``, as ``compact.py``).
    seed : int
        Packing seed when ``seed`` is not a factor.
    pressure : Mapping
        ``method`` ("search" | "relation"), ``porosity_measure``, ``prior`` (Path of a CSV),
        ``tolerance`` [-] (absolute porosity), ``max_compactions``, ``bounds`` (Pa, Pa).
    z : Mapping
        ``source`` (one of :data:`Z_SOURCES`) and ``value`` (for "given").
    compaction, disintegration : Mapping
        Extra parameters for the two scripts (SI, as the scripts take them).
    stages : tuple[str, ...]
        Jobs of a point: ("compaction", "disintegration") or ("compaction",).
    released_times : tuple[float, ...]
        Times [s] at which the released fraction is reported.
    threads : int
        OpenMP threads of each YADE process.
    timeout : float or None
        Wall-time limit of one YADE process [s].
    """

    name: str
    description: str
    source: str
    path: Path
    factors: Mapping
    particles: int | None
    scale: float
    die_radius: float | None
    seed: int
    pressure: Mapping
    z: Mapping
    compaction: Mapping
    disintegration: Mapping
    stages: tuple
    released_times: tuple
    threads: int
    timeout: float | None
    raw: Mapping = field(default_factory=lambda: MappingProxyType({}), compare=False, repr=False)

    @property
    def n_points(self) -> int:
        """Number of points of the full-factorial design."""
        return math.prod(len(v) for v in self.factors.values())


# --------------------------------------------------------------------------- helpers


def _table(path, data, key, required=False) -> dict:
    if key not in data:
        if required:
            fail(path, key, None, "missing required table", f"a [{key}] table")
        return {}
    if not isinstance(data[key], dict):
        fail(path, key, data[key], "expected a table", f"a [{key}] table")
    return data[key]


def _unknown(path, table: dict, allowed, prefix: str) -> None:
    extra = sorted(set(table) - set(allowed))
    if extra:
        fail(path, f"{prefix}.{extra[0]}", table[extra[0]], "unknown key", f"one of {sorted(allowed)}")


def _number(path, key, v, lo=None, hi=None, lo_open=False, hi_open=False, integer=False) -> float:
    """``v`` checked against the :class:`params.schema.Range` ``lo``..``hi``; errors name the file and key."""
    rng = Range(lo, hi, lo_open, hi_open, integer)
    problem = rng.problem(v)
    if problem:
        fail(path, key, v, problem, rng.text())
    return int(v) if integer else float(v)


def _text(path, key, v, choices=None) -> str:
    if choices is not None:
        if v not in choices:
            fail(path, key, v, "unknown value", f"one of {list(choices)}")
    elif not isinstance(v, str) or not v.strip():
        fail(path, key, v, "expected a text value", "a non-empty string")
    return v


def _levels(path, key, v, check) -> tuple:
    if not isinstance(v, list) or not v:
        fail(path, key, v, "expected a non-empty list of levels", "e.g. [10, 15, 22]")
    out = tuple(check(f"{key}[{i}]", x) for i, x in enumerate(v))
    if len(set(out)) != len(out):
        fail(path, key, v, "levels repeat", "distinct levels")
    return out


def _resolve(p: str, spec_path=None, key: str = "path") -> Path:
    """A path a spec names: an absolute path as typed; a relative one inside the spec's folder (if it is there)
    or else inside the project, never outside both (``../`` cannot climb out)."""
    q = Path(p)
    if q.is_absolute():
        return q
    bases = ([Path(spec_path).resolve().parent] if spec_path is not None else []) + [PROJECT_ROOT.resolve()]
    for base in bases:
        cand = (base / q).resolve()
        if cand.is_relative_to(base) and cand.exists():
            return cand
    base = bases[-1]
    cand = (base / q).resolve()
    if not cand.is_relative_to(base):
        fail(
            spec_path,
            key,
            p,
            "a relative path outside the spec's folder and the project",
            "a path inside the spec's folder or the project, or an absolute path",
        )
    return cand


def _scalar_params(path, prefix, table) -> dict:
    """Passthrough parameters: scalars, short lists or flat dicts (they go into a yade-batch table)."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            if not all(isinstance(x, (int, float, str, bool)) for x in v.values()):
                fail(
                    path,
                    f"{prefix}.{k}",
                    v,
                    "nested tables are not passed to the scripts",
                    "a flat table of numbers or strings",
                )
        elif isinstance(v, list):
            if not all(isinstance(x, (int, float, str, bool)) for x in v):
                fail(path, f"{prefix}.{k}", v, "expected a list of scalars", "a list of numbers or strings")
        elif isinstance(v, str):
            if any(c.isspace() for c in v):
                fail(
                    path,
                    f"{prefix}.{k}",
                    v,
                    "yade-batch table values cannot contain whitespace",
                    "a string without spaces",
                )
        elif not isinstance(v, (int, float, bool)):
            fail(path, f"{prefix}.{k}", v, "unsupported value", "a number, string, list or flat table")
        out[k] = v
    return out


# --------------------------------------------------------------------------- loading


def load_spec(path) -> DoESpec:
    """Read and validate a DoE spec (see the module docstring for the format).

    Parameters
    ----------
    path : str or Path
        A TOML file, or a bare name looked up in ``params/doe/`` (``"thesis"`` -> ``params/doe/thesis.toml``).

    Returns
    -------
    DoESpec

    Raises
    ------
    params.ParameterError
        On any malformed key or value, naming file, key, value and allowed range.
    """
    path = Path(path)
    if not path.suffix and not path.exists():
        path = DOE_DIR / f"{path.name}.toml"
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}") from None
    tables = (
        "doe",
        "factors",
        "formulation",
        "tablet",
        "pressure",
        "z",
        "compaction",
        "disintegration",
        "results",
        "run",
    )
    _unknown(path, data, tables, "<top>")

    doe = _table(path, data, "doe", required=True)
    _unknown(path, doe, ("name", "description", "source", "stages"), "doe")
    for k in ("name", "description", "source"):
        if k not in doe:
            fail(path, f"doe.{k}", None, "missing required key", "a non-empty string")
    name = _text(path, "doe.name", doe["name"])
    if not all(c.isalnum() or c in "-_" for c in name):
        fail(path, "doe.name", name, "names folders and tables", "letters, digits, '-' and '_'")
    stages = doe.get("stages", list(STAGES))
    if stages not in (list(STAGES), ["compaction"]):
        fail(path, "doe.stages", stages, "unknown stage list", '["compaction", "disintegration"] or ["compaction"]')

    fac = _table(path, data, "factors", required=True)
    _unknown(path, fac, FACTORS, "factors")
    if "eps0_pct" not in fac:
        fail(path, "factors.eps0_pct", None, "missing required factor", "a list of levels in %")
    general = [k for k in ("disintegrant", "disintegrant_pct", "fraction_pct") if k in fac]
    if "c_ccs_pct" in fac and general:
        fail(
            path,
            f"factors.{general[0]}",
            fac[general[0]],
            "given with c_ccs_pct (Table 6.3's PH101/CCS levels)",
            "c_ccs_pct alone, or disintegrant = [...] with disintegrant_pct (and fraction_pct)",
        )
    if "c_ccs_pct" not in fac and "disintegrant_pct" not in fac:
        fail(path, "factors.c_ccs_pct", None, "missing required factor", "c_ccs_pct, or disintegrant_pct, in %")
    factors = {
        "eps0": tuple(
            x / 100
            for x in _levels(path, "factors.eps0_pct", fac["eps0_pct"], lambda k, x: _number(path, k, x, 1.0, 60.0))
        )
    }
    level_key = "c_ccs_pct" if "c_ccs_pct" in fac else "disintegrant_pct"
    factors["c_ccs" if level_key == "c_ccs_pct" else "c_dis"] = tuple(
        x / 100
        for x in _levels(
            path, f"factors.{level_key}", fac[level_key], lambda k, x: _number(path, k, x, 0.0, 100.0, hi_open=True)
        )
    )
    form_tab = _table(path, data, "formulation")
    _unknown(path, form_tab, ("main",), "formulation")
    if general:
        import params

        library = params.load_materials()
        names = sorted(library)
        main = _text(path, "formulation.main", form_tab.get("main", "PH101"), names)
        factors["disintegrant"] = _levels(
            path, "factors.disintegrant", fac.get("disintegrant", ["CCS"]), lambda k, x: _text(path, k, x, names)
        )
        fr = fac.get("fraction_pct", {})
        if not isinstance(fr, dict):
            fail(path, "factors.fraction_pct", fr, "expected a table", "{MATERIAL = [levels in %], ...}")
        for m, levels in fr.items():
            if m not in library or m == main or m in factors["disintegrant"]:
                fail(
                    path,
                    f"factors.fraction_pct.{m}",
                    levels,
                    "not a further library material of the blend",
                    f"one of {names} other than the main material and the disintegrants",
                )
            factors[f"frac_{m}"] = tuple(
                x / 100
                for x in _levels(
                    path,
                    f"factors.fraction_pct.{m}",
                    levels,
                    lambda k, x: _number(path, k, x, 0.0, 100.0, hi_open=True),
                )
            )
        most = max(factors["c_dis"]) + sum(max(v) for k, v in factors.items() if k.startswith("frac_"))
        if not most < 1.0:
            fail(
                path,
                "factors",
                f"{100 * most:g} % besides {main}",
                "leaves no main material at the largest levels",
                "disintegrant_pct + fraction_pct below 100",
            )
        factors["main"] = (main,)
    elif form_tab:
        fail(
            path, "formulation.main", form_tab.get("main"), "only with disintegrant_pct", "leave it out with c_ccs_pct"
        )
    if "scheme" in fac:
        factors["scheme"] = _levels(path, "factors.scheme", fac["scheme"], lambda k, x: _text(path, k, x, SCHEMES))
    if "seed" in fac:
        factors["seed"] = _levels(
            path, "factors.seed", fac["seed"], lambda k, x: _number(path, k, x, 0, 2**32 - 1, integer=True)
        )

    tab = _table(path, data, "tablet")
    _unknown(path, tab, ("particles", "scale", "die_radius_mm", "seed"), "tablet")
    if "particles" in tab and "scale" in tab:
        fail(
            path,
            "tablet.particles",
            tab["particles"],
            "give either particles or scale, not both",
            "one of tablet.particles, tablet.scale",
        )
    particles = (
        _number(path, "tablet.particles", tab["particles"], 20, 1e7, integer=True) if "particles" in tab else None
    )
    scale = _number(path, "tablet.scale", tab.get("scale", 1.0), 0.0, 1.0, lo_open=True)
    die_radius = (
        _number(path, "tablet.die_radius_mm", tab["die_radius_mm"], 0.0, 10.0, lo_open=True) * 1e-3
        if "die_radius_mm" in tab
        else None
    )
    if particles is not None and die_radius is None:
        fail(
            path, "tablet.die_radius_mm", None, "a fixed particle count needs the die radius", "a number in (0, 10] mm"
        )
    seed = _number(path, "tablet.seed", tab.get("seed", 1), 0, 2**32 - 1, integer=True)

    pr = _table(path, data, "pressure")
    _unknown(
        path, pr, ("method", "porosity_measure", "prior", "tolerance_pct", "max_compactions", "bounds_MPa"), "pressure"
    )
    prior = _resolve(
        _text(path, "pressure.prior", pr.get("prior", "docs/validation/compaction.csv")), path, "pressure.prior"
    )
    prior_kind = "a CSV with formulation, pressure_MPa, simulated_porosity_pct (see doe.pressure)"
    if not prior.is_file():
        fail(path, "pressure.prior", str(prior), "file not found" if not prior.exists() else "not a file", prior_kind)
    try:
        from .pressure import read_prior

        read_prior(prior)
    except Exception:  # nothing of the refused file's content goes into the message
        fail(path, "pressure.prior", str(prior), "not a readable pressure-prior CSV", prior_kind)
    bounds = pr.get("bounds_MPa", [20.0, 1000.0])
    if not (isinstance(bounds, list) and len(bounds) == 2):
        fail(path, "pressure.bounds_MPa", bounds, "expected [low, high]", "two numbers in (0, 2000] MPa, low < high")
    lo_b, hi_b = (
        _number(path, f"pressure.bounds_MPa[{i}]", b, 0.0, 2000.0, lo_open=True) for i, b in enumerate(bounds)
    )
    if not lo_b < hi_b:
        fail(path, "pressure.bounds_MPa", bounds, "low must be below high", "[low, high] with low < high")
    method = _text(path, "pressure.method", pr.get("method", "search"), PRESSURE_METHODS)
    pressure = {
        "method": method,
        "porosity_measure": _text(
            path, "pressure.porosity_measure", pr.get("porosity_measure", "voxel"), POROSITY_MEASURES
        ),
        "prior": prior,
        "tolerance": _number(path, "pressure.tolerance_pct", pr.get("tolerance_pct", 0.5), 0.0, 10.0, lo_open=True)
        / 100,
        "max_compactions": _number(
            path,
            "pressure.max_compactions",
            pr.get("max_compactions", 4 if method == "search" else 1),
            1,
            20,
            integer=True,
        ),
        "bounds": (lo_b * 1e6, hi_b * 1e6),
    }
    if method == "relation" and pressure["max_compactions"] != 1:
        fail(
            path,
            "pressure.max_compactions",
            pressure["max_compactions"],
            "method 'relation' runs one compaction per point",
            "1 (or method = 'search')",
        )

    zt = _table(path, data, "z")
    _unknown(path, zt, ("source", "value"), "z")
    zsrc = _text(path, "z.source", zt.get("source", "auto"), Z_SOURCES)
    zval = None
    if zsrc == "given":
        if "value" not in zt:
            fail(path, "z.value", None, "z.source = 'given' needs a value", "a number in (0, 1)")
        zval = _number(path, "z.value", zt["value"], 0.0, 1.0, lo_open=True, hi_open=True)
    elif "value" in zt:
        fail(
            path,
            "z.value",
            zt["value"],
            f"a value is only used with z.source = 'given' (here {zsrc!r})",
            "no z.value, or z.source = 'given'",
        )
    z = {"source": zsrc, "value": zval}

    comp = _scalar_params(path, "compaction", _table(path, data, "compaction"))
    owned = sorted(set(comp) & COMPACTION_OWNED)
    if owned:
        fail(
            path,
            f"compaction.{owned[0]}",
            comp[owned[0]],
            "set by the DoE for every point",
            f"any compact.py parameter except {sorted(COMPACTION_OWNED)}",
        )
    dis = _scalar_params(path, "disintegration", _table(path, data, "disintegration"))
    owned = sorted(set(dis) & DISINTEGRATION_OWNED)
    if owned:
        fail(
            path,
            f"disintegration.{owned[0]}",
            dis[owned[0]],
            "set by the DoE for every point",
            f"any disintegrate.py parameter except {sorted(DISINTEGRATION_OWNED)}",
        )
    if "scheme" in fac and "scheme" in dis:
        fail(path, "disintegration.scheme", dis["scheme"], "scheme is a factor of this DoE", "no disintegration.scheme")
    dis.setdefault("liquid_mode", "model")
    _text(path, "disintegration.liquid_mode", dis["liquid_mode"], LIQUID_MODES)
    if dis["liquid_mode"] == "power_law":
        fail(
            path,
            "disintegration.liquid_mode",
            "power_law",
            "the Table 5.6 power laws exist only for the six measured tablets, not for DoE points",
            "'model' (Darcy/Carman-Kozeny front with z)",
        )
    if "scheme" in dis:
        _text(path, "disintegration.scheme", dis["scheme"], SCHEMES)
    for k in ("end_time", "snapshot_interval"):
        if k in dis:
            _number(path, f"disintegration.{k}", dis[k], 0.0, 1e5, lo_open=True)

    res = _table(path, data, "results")
    _unknown(path, res, ("released_times_s",), "results")
    rt = res.get("released_times_s", [])
    if not isinstance(rt, list):
        fail(path, "results.released_times_s", rt, "expected a list", "a list of times in s, e.g. [5, 10, 20]")
    released = tuple(
        _number(path, f"results.released_times_s[{i}]", t, 0.0, 1e5, lo_open=True) for i, t in enumerate(rt)
    )

    run = _table(path, data, "run")
    _unknown(path, run, ("threads", "timeout_s"), "run")
    threads = _number(path, "run.threads", run.get("threads", 1), 1, 64, integer=True)
    timeout = _number(path, "run.timeout_s", run["timeout_s"], 1.0, 1e7) if "timeout_s" in run else None

    spec = DoESpec(
        name=name,
        description=_text(path, "doe.description", doe["description"]),
        source=_text(path, "doe.source", doe["source"]),
        path=path.resolve(),
        factors=MappingProxyType(factors),
        particles=particles,
        scale=scale,
        die_radius=die_radius,
        seed=seed,
        pressure=MappingProxyType(pressure),
        z=MappingProxyType(z),
        compaction=MappingProxyType(comp),
        disintegration=MappingProxyType(dis),
        stages=tuple(stages),
        released_times=released,
        threads=threads,
        timeout=timeout,
        raw=MappingProxyType(data),
    )
    _check_points(spec)
    return spec


def _check_points(spec: DoESpec) -> None:
    """Every level combination must map to a formulation, a z and valid compaction parameters."""
    from . import zfactor

    path = spec.path
    for c in spec.factors.get("c_ccs", ()):
        try:
            formulation_for(c, spec.factors["eps0"][0])
        except ParameterError as exc:
            fail(
                path,
                "factors.c_ccs_pct",
                round(100 * c, 6),
                str(exc),
                "CCS contents of the formulations in params/formulations.toml",
            )
    for eps in spec.factors["eps0"]:
        for c in spec.factors.get("c_ccs", ()):
            try:
                zfactor.resolve(spec.z["source"], eps, c, spec.z["value"])
            except (ParameterError, ValueError) as exc:
                fail(
                    path,
                    "z.source",
                    spec.z["source"],
                    f"no z for eps0 = {100 * eps:g} %, c_CCS = {100 * c:g} %: {exc}",
                    f"one of {list(Z_SOURCES)} that covers every point",
                )
    try:
        points = expand(spec)
    except ValueError as exc:  # a point whose blend no z source covers
        fail(path, "z.source", spec.z["source"], str(exc), "'given' (with z.value) for blends the regressions miss")
    import tempfile

    import params
    from compaction.config import validate

    for p in points:
        comp = dict(p.jobs[0].params)
        try:
            lo, hi = spec.pressure["bounds"]
            with tempfile.TemporaryDirectory() as tmp:
                if "formulation_toml" in p.info:  # a generated blend: check it as the point will write it
                    ff = Path(tmp) / "formulation.toml"
                    ff.write_text(p.info["formulation_toml"])
                    comp["formulation_file"] = str(ff)
                pressure = min(max(p.info["pressure_prior_Pa"], lo), hi)
                validate({**comp, "pressure": pressure, "out": "x"}, source=str(path))
                params.clear_formulation_file()
        except ParameterError as exc:
            params.clear_formulation_file()
            raise ParameterError(f"{path}: [compaction] for point {p.id}: {exc}") from None
    _check_disintegration(spec)


def _check_disintegration(spec: DoESpec) -> None:
    """``[disintegration]``: unknown keys, and every value's type and range as disintegrate.py declares them
    (``disintegration.config.PARAMETERS``), are errors when the spec loads - not after the compactions."""
    if "disintegration" not in spec.stages:
        return
    from disintegration import config as dcfg

    known = set(DISINTEGRATION_KNOWN) | set(dcfg.DEFAULTS)
    extra = sorted(set(spec.disintegration) - known)
    if extra:
        fail(
            spec.path,
            f"disintegration.{extra[0]}",
            spec.disintegration[extra[0]],
            "unknown disintegrate.py parameter",
            f"one of {sorted(known - DISINTEGRATION_OWNED)}",
        )
    try:
        dcfg.PARAMETERS.check({k: v for k, v in spec.disintegration.items() if k in dcfg.DEFAULTS})
    except ParameterError as exc:
        raise ParameterError(f"{spec.path}: [disintegration] {exc}") from None
