"""Validated parameter library: materials, DEM, liquid and formulations (TOML with provenance).

The tables live beside this module (``materials.toml``, ``dem.toml``,
``liquid.toml``, ``formulations.toml``); every number carries its unit and
source, and is converted to SI and checked on load (:mod:`params.schema`).
Loaders return immutable records; a malformed file raises
:class:`ParameterError` naming file, key, value and allowed range before any
simulation starts.

Public API::

    load_material(name)        -> Material
    load_materials(path=None)  -> {name: Material}
    load_formulation(name)     -> Formulation
    load_formulations(path=None)
    load_dem(path=None)        -> Record of sections (luding, timestep, ...)
    load_liquid(path=None)     -> LiquidParams
    load_tablets(path=None)    -> {"experimental": Record, "simulated": Record}
    load_doe(name="thesis")    -> Record
    water_density()            -> float [kg/m^3]
    use_formulation_file(path) -> FormulationFile (a user's file, laid over the library)
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

from .schema import Field, ParameterError, Quantity, fail, parse_field, parse_table, positive

HERE = Path(__file__).resolve().parent
MATERIALS_FILE = HERE / "materials.toml"
DEM_FILE = HERE / "dem.toml"
LIQUID_FILE = HERE / "liquid.toml"
FORMULATIONS_FILE = HERE / "formulations.toml"

__all__ = [
    "Formulation",
    "LiquidParams",
    "Material",
    "ParameterError",
    "Record",
    "load_doe",
    "load_dem",
    "load_formulation",
    "load_formulations",
    "load_liquid",
    "load_material",
    "load_materials",
    "load_tablets",
    "luding_parameters",
    "water_density",
    "FormulationFile",
    "active_formulation_file",
    "load_formulation_file",
    "use_formulation_file",
    "clear_formulation_file",
    "DEM_PARAMS",
]


def _read(path: Path) -> dict:
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}") from None


def _section(path, data: dict, key: str, required=True) -> dict:
    if key not in data:
        if required:
            fail(path, key, None, "missing required table", f"a [{key}] table")
        return {}
    if not isinstance(data[key], dict):
        fail(path, key, data[key], "expected a table", f"a [{key}] table")
    return data[key]


def _no_unknown(path, data: dict, allowed: set[str], prefix: str = "") -> None:
    unknown = set(data) - allowed
    if unknown:
        k = sorted(unknown)[0]
        fail(path, f"{prefix}{k}", data[k], "unknown table or key", f"one of {sorted(allowed)}")


@dataclass(frozen=True)
class Record:
    """An immutable, validated table: SI values by attribute, with provenance.

    Attributes are the table's keys (floats in SI, tuples for lists, strings
    for text); ``sources``, ``sd`` and ``units`` map keys to the source text,
    standard deviation (SI) and the unit written in the file.
    """

    name: str
    values: Mapping
    sources: Mapping
    sd: Mapping
    units: Mapping

    def __getattr__(self, key):
        values = object.__getattribute__(self, "values")
        if key in values:
            return values[key]
        raise AttributeError(f"{object.__getattribute__(self, 'name')} has no parameter {key!r}")

    def __getitem__(self, key):
        return self.values[key]

    def __contains__(self, key):
        return key in self.values

    def as_dict(self) -> dict:
        """Plain ``{key: value}`` copy (SI)."""
        return dict(self.values)


def _record(name: str, parsed: dict) -> Record:
    values, sources, sd, units = {}, {}, {}, {}
    for k, v in parsed.items():
        if isinstance(v, Quantity):
            values[k] = v.value
            sources[k] = v.source
            units[k] = v.unit
            if v.sd is not None:
                sd[k] = v.sd
        else:
            values[k] = v
    return Record(
        name, MappingProxyType(values), MappingProxyType(sources), MappingProxyType(sd), MappingProxyType(units)
    )


def _parse_record(path, prefix, raw, schema) -> Record:
    return _record(prefix, parse_table(path, prefix, raw, schema))


# --------------------------------------------------------------------------- materials

MATERIAL_SCHEMA = {
    "description": Field("text"),
    "d50": positive("length"),
    "s50": Field("dimensionless", lo=0.0, hi=1.0, lo_open=True),
    "true_density": positive("density"),
    "q_max": Field("dimensionless", lo=1.0),
    "diffusivity": positive("diffusivity"),
    "delta_r_max": Field("length", lo=0.0),
    "rmse": Field("length", lo=0.0),
    "d10": positive("length", required=False),
    "d90": positive("length", required=False),
    "friction_angle": Field("angle", lo=0.0, hi=math.pi / 2, required=False),
}

WATER_SCHEMA = {"description": Field("text"), "density": positive("density")}


@dataclass(frozen=True)
class Material:
    """A particulate material (Tables 4.1, 4.2, 5.1, 5.2, 5.5), SI units.

    Attributes
    ----------
    d50, d10, d90 : float
        Particle diameters [m] (``d10``/``d90`` ``None`` where not measured).
    s50 : float
        Circularity [-].
    true_density : float
        [kg/m^3].
    q_max : float
        Maximum absorption ratio [-].
    diffusivity : float
        Water diffusion coefficient ``D`` [m^2/s].
    delta_r_max, rmse : float
        Single-particle swelling capacity and fit error of Table 4.2 [m].
    friction_angle : float or None
        [rad] (Table 5.5).
    """

    name: str
    description: str
    d50: float
    s50: float
    true_density: float
    q_max: float
    diffusivity: float
    delta_r_max: float
    rmse: float
    d10: float | None = None
    d90: float | None = None
    friction_angle: float | None = None
    sd: Mapping = field(default_factory=lambda: MappingProxyType({}), compare=False)
    sources: Mapping = field(default_factory=lambda: MappingProxyType({}), compare=False)

    @property
    def r50(self) -> float:
        """Median radius ``d50 / 2`` [m]."""
        return self.d50 / 2.0


def _material(path, name, raw) -> Material:
    rec = _parse_record(path, f"material.{name}", raw, MATERIAL_SCHEMA)
    v = dict(rec.values)
    d10, d50, d90 = v["d10"], v["d50"], v["d90"]
    if d10 is not None and not d10 < d50:
        fail(path, f"material.{name}.d10", f"{d10:.4g} m", "d10 must be smaller than d50", f"< d50 = {d50:g} m")
    if d90 is not None and not d90 > d50:
        fail(path, f"material.{name}.d90", f"{d90:.4g} m", "d90 must be larger than d50", f"> d50 = {d50:g} m")
    return Material(name=name, **v, sd=rec.sd, sources=rec.sources)


@lru_cache(maxsize=None)
def _materials_cached(path: Path) -> tuple:
    data = _read(path)
    _no_unknown(path, data, {"material", "liquid"})
    liquids = _section(path, data, "liquid", required=False)
    _no_unknown(path, liquids, {"water"}, "liquid.")
    water = _parse_record(path, "liquid.water", liquids["water"], WATER_SCHEMA) if "water" in liquids else None
    mats = _section(path, data, "material")
    if not mats:
        fail(path, "material", mats, "no materials defined", "at least one [material.NAME] table")
    materials = {name: _material(path, name, raw) for name, raw in mats.items()}
    return MappingProxyType(materials), water


def load_materials(path: str | Path | None = None) -> Mapping[str, Material]:
    """All materials of a materials file (default ``params/materials.toml``, with those of an active formulation
    file, :func:`use_formulation_file`)."""
    lib = _materials_cached(Path(path or MATERIALS_FILE).resolve())[0]
    return _overlay_mapping(lib, _ACTIVE[0].materials) if _ACTIVE and path is None else lib


def load_material(name: str, path: str | Path | None = None) -> Material:
    """One validated, immutable material record by name (e.g. ``"PH101"``, ``"CCS"``)."""
    materials = load_materials(path)
    if name not in materials:
        raise ParameterError(f"{path or MATERIALS_FILE}: unknown material {name!r}; known: {sorted(materials)}")
    return materials[name]


def water_density(path: str | Path | None = None) -> float:
    """Density of water [kg/m^3] from ``[liquid.water]`` of the materials file."""
    p = Path(path or MATERIALS_FILE).resolve()
    water = _materials_cached(p)[1]
    if water is None:
        fail(p, "liquid.water", None, "missing required table", "a [liquid.water] table with density")
    return water.density


# --------------------------------------------------------------------------- DEM


def _frac(**kw):
    return Field("dimensionless", **kw)


DEM_SCHEMA = {
    "luding": {
        "k1": positive("stiffness"),
        "kp": positive("stiffness"),
        "kc_over_k1": _frac(lo=0.0),
        "ks_over_k1": _frac(lo=0.0, lo_open=True),
        "phi_f": _frac(lo=0.0, hi=1.0, lo_open=True),
        "g0": Field("damping_coefficient", lo=0.0),
    },
    "timestep": {
        "compaction": positive("time"),
        "disintegration": positive("time"),
        "swelling_update_steps": Field("count", lo=1.0, integer=True),
        "settling_steps": Field("count", lo=0.0, integer=True),
    },
    "damping": {
        "compaction": _frac(lo=0.0, hi=1.0, hi_open=True),
        "swelling_power_law": _frac(lo=0.0, hi=1.0, hi_open=True),
        "swelling_model": _frac(lo=0.0, hi=1.0, hi_open=True),
    },
    "die": {
        "radius": positive("length"),
        "height": positive("length"),
        "facet_segments": Field("count", lo=3.0, integer=True),
    },
    "punch": {
        "loading_speed": positive("speed"),
        "unloading_speed": positive("speed"),
        "experimental_speed": positive("speed"),
    },
    "contact_detection": {
        "aabb_enlarge_factor": _frac(lo=1.0),
        "interaction_detection_factor": _frac(lo=1.0),
    },
    "porosity": {
        "voxel_resolution": Field("count", lo=10.0, integer=True),
        "box_shrink_d50": Field("count", lo=0.0),
    },
}

PSD_SCHEMA = {"dem_d50": positive("length"), "r_rel_fuzz": _frac(lo=0.0, hi=1.0, hi_open=True)}


@lru_cache(maxsize=None)
def _dem_cached(path: Path) -> Record:
    data = _read(path)
    _no_unknown(path, data, set(DEM_SCHEMA) | {"psd", "luding_calibrated"})
    sections = {
        name: _parse_record(path, name, _section(path, data, name), schema) for name, schema in DEM_SCHEMA.items()
    }
    _check_luding(path, "luding", sections["luding"])
    psd = {
        name: _parse_record(path, f"psd.{name}", raw, PSD_SCHEMA) for name, raw in _section(path, data, "psd").items()
    }
    sections["psd"] = MappingProxyType(psd)
    calibrated = {}
    for name, raw in _section(path, data, "luding_calibrated", required=False).items():
        if not isinstance(raw, dict):
            fail(
                path,
                f"luding_calibrated.{name}",
                raw,
                "expected a table",
                f"a [luding_calibrated.{name}] table of the [luding] keys",
            )
        calibrated[name] = _parse_record(path, f"luding_calibrated.{name}", raw, DEM_SCHEMA["luding"])
        _check_luding(path, f"luding_calibrated.{name}", calibrated[name])
    sections["luding_calibrated"] = MappingProxyType(calibrated)
    return Record("dem", MappingProxyType(sections), MappingProxyType({}), MappingProxyType({}), MappingProxyType({}))


def _check_luding(path, key, lud) -> None:
    if not lud.k1 < lud.kp:
        fail(
            path,
            f"{key}.k1",
            f"{lud.k1:g} N/m",
            f"the Luding law needs k1 < kp (kp = {lud.kp:g} N/m)",
            f"(0, {lud.kp:g}) N/m",
        )


def load_dem(path: str | Path | None = None) -> Record:
    """DEM parameters (``params/dem.toml``): ``.luding``, ``.timestep``, ``.damping``, ``.die``,
    ``.punch``, ``.contact_detection``, ``.porosity`` (records), ``.psd`` and ``.luding_calibrated``
    ({material: record})."""
    dem = _dem_cached(Path(path or DEM_FILE).resolve())
    if not (_ACTIVE and path is None and _ACTIVE[0].psd):
        return dem
    values = dict(dem.values, psd=_overlay_mapping(dem.psd, _ACTIVE[0].psd))
    return Record(dem.name, MappingProxyType(values), dem.sources, dem.sd, dem.units)


DEM_PARAMS = ("thesis", "calibrated")
"""Named Luding parameter sets: the thesis's one set for every material (``[luding]``, Table 5.5/5.7)
and the per-material set fitted to Table 5.8's porosities inside the tablet (``[luding_calibrated.<material>]``)."""


def dem_d50(material: str, path: str | Path | None = None) -> float:
    """D50 [m] of a material's DEM spheres: that of its DEM size distribution (``params/dem.toml``
    ``[psd.<material>]``) where it has one, else its measured D50 (Table 4.1, ``params/materials.toml``)."""
    dem = load_dem(path)
    return dem.psd[material].dem_d50 if material in dem.psd else load_materials()[material].d50


def main_d50(formulation: "str | Formulation") -> float:
    """D50 [m] of the DEM spheres of a formulation's main material (:attr:`Formulation.main_material`)."""
    form = load_formulation(formulation) if isinstance(formulation, str) else formulation
    return dem_d50(form.main_material)


def luding_parameters(dem_params: str, material: str, path: str | Path | None = None) -> Record:
    """The Luding record (k1, kp [N/m], kc_over_k1, ks_over_k1, phi_f, g0 [N s/m]) of ``material`` in a named set.

    Raises :class:`ParameterError` for an unknown set name, or a material the calibrated set has no entry for.
    """
    dem = load_dem(path)
    own = _ACTIVE[0].luding.get(material) if _ACTIVE and path is None else None
    if own:  # the active formulation file's own values for this material, over the named set
        base = _luding_set(dem, dem_params, material, path)
        values = dict(base.values, **{k: q.value for k, q in own.items()})
        sources = dict(base.sources, **{k: q.source for k, q in own.items()})
        return Record(base.name, MappingProxyType(values), MappingProxyType(sources), base.sd, base.units)
    return _luding_set(dem, dem_params, material, path)


def _luding_set(dem, dem_params: str, material: str, path) -> Record:
    if dem_params == "thesis":
        return dem.luding
    if dem_params == "calibrated":
        if material not in dem.luding_calibrated:
            fail(
                path or DEM_FILE,
                f"luding_calibrated.{material}",
                None,
                "no calibrated Luding parameters for this material",
                f"a material of {sorted(dem.luding_calibrated)}, or dem_params = 'thesis'",
            )
        return dem.luding_calibrated[material]
    raise ParameterError(
        f"dem_params = {dem_params!r}: unknown Luding parameter set; allowed: one of {list(DEM_PARAMS)}"
    )


# --------------------------------------------------------------------------- liquid

LIQUID_WATER_SCHEMA = {
    "surface_tension": positive("surface_tension"),
    "viscosity": positive("viscosity"),
    "contact_angle": Field("angle", lo=0.0, hi=math.pi / 2, hi_open=True),
}
POWER_LAW_SCHEMA = {"a": positive("length_per_time_power"), "b": positive("dimensionless")}
Z_SCHEMA = {"z": positive("dimensionless"), "rmse": Field("length", lo=0.0)}
Z_REGRESSION_SCHEMA = {
    "ph101_prefactor": positive("dimensionless"),
    "ph101_exponent": positive("dimensionless"),
    "ccs_intercept": positive("dimensionless"),
    "ccs_slope": Field("dimensionless"),
    "reference_porosity": Field("fraction", lo=0.0, hi=1.0, lo_open=True, hi_open=True),
}
Z_EXPONENT_SCHEMA = {
    "c_ccs": Field("fraction", lo=0.0, hi=1.0),
    "eps0": Field("fraction", lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    "b": positive("dimensionless"),
    "z": positive("dimensionless"),
}
FRONT_MODEL_SCHEMA = {
    "pore_window": positive("length"),
    "max_pore_radius": positive("length"),
    "freeze_distance": Field("length", lo=0.0),
    "initial_porosity_depth": Field("length", lo=0.0),
    "cell_porosity_min": _frac(lo=0.0, hi=1.0),
    "cell_porosity_max": _frac(lo=0.0, hi=1.0, lo_open=True),
}


@dataclass(frozen=True)
class LiquidParams:
    """Liquid-penetration parameters (``params/liquid.toml``), SI units."""

    water: Record
    power_law: Mapping
    z_calibrated: Mapping
    z_regression: Record
    z_exponent_method: Mapping
    front_model: Record


def _named(path, data, key, schema) -> Mapping:
    return MappingProxyType(
        {n: _parse_record(path, f"{key}.{n}", raw, schema) for n, raw in _section(path, data, key).items()}
    )


@lru_cache(maxsize=None)
def _liquid_cached(path: Path) -> LiquidParams:
    data = _read(path)
    keys = {"water", "power_law", "z_calibrated", "z_regression", "z_exponent_method", "front_model"}
    _no_unknown(path, data, keys)
    lp = LiquidParams(
        water=_parse_record(path, "water", _section(path, data, "water"), LIQUID_WATER_SCHEMA),
        power_law=_named(path, data, "power_law", POWER_LAW_SCHEMA),
        z_calibrated=_named(path, data, "z_calibrated", Z_SCHEMA),
        z_regression=_parse_record(path, "z_regression", _section(path, data, "z_regression"), Z_REGRESSION_SCHEMA),
        z_exponent_method=_named(path, data, "z_exponent_method", Z_EXPONENT_SCHEMA),
        front_model=_parse_record(path, "front_model", _section(path, data, "front_model"), FRONT_MODEL_SCHEMA),
    )
    fm = lp.front_model
    if not fm.cell_porosity_min < fm.cell_porosity_max:
        fail(
            path,
            "front_model.cell_porosity_min",
            fm.cell_porosity_min,
            "must be below cell_porosity_max",
            f"< {fm.cell_porosity_max:g}",
        )
    return lp


def load_liquid(path: str | Path | None = None) -> LiquidParams:
    """Liquid parameters: Table 6.1 water, Table 5.6 power laws, Tables 6.4/6.5 and the regressions."""
    lp = _liquid_cached(Path(path or LIQUID_FILE).resolve())
    if not (_ACTIVE and path is None):
        return lp
    from dataclasses import replace

    ff = _ACTIVE[0]
    return replace(
        lp, power_law=_overlay_mapping(lp.power_law, ff.power_law), z_calibrated=_overlay_mapping(lp.z_calibrated, ff.z)
    )


# --------------------------------------------------------------------------- formulations

FORMULATION_SCHEMA = {
    "description": Field("text"),
    "pressure": positive("pressure"),
    "porosity": Field("fraction", lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    "experimental_porosity": Field("fraction", lo=0.0, hi=1.0, lo_open=True, hi_open=True),
}
FRACTION = Field("fraction", lo=0.0, hi=1.0, lo_open=True)
COUNT = Field("count", lo=1.0, integer=True)
TABLET_SCHEMA = {"description": Field("text"), "diameter": positive("length"), "thickness": positive("length")}
DOE_SCHEMA = {
    "description": Field("text"),
    "porosity": Field("fraction", lo=0.0, hi=1.0, lo_open=True, hi_open=True, many=True),
    "c_ccs": Field("fraction", lo=0.0, hi=1.0, hi_open=True, many=True),
}


@dataclass(frozen=True)
class Formulation:
    """A tablet formulation (Tables 5.3, 5.4, 5.8), SI units.

    Attributes
    ----------
    components : Mapping[str, float]
        Mass fraction of each material [-] (sums to 1).
    pressure : float
        Compaction pressure [Pa] (sum convention of the thesis script).
    porosity : float
        Nominal porosity [-] (Table 5.3).
    experimental_porosity, experimental_porosity_sd : float
        Measured porosity and its standard deviation [-] (Table 5.8).
    dem_particles : Mapping[str, int]
        Particle counts of the thesis's DEM tablets (Table 5.4).
    """

    name: str
    description: str
    components: Mapping
    pressure: float
    porosity: float
    experimental_porosity: float
    experimental_porosity_sd: float | None
    dem_particles: Mapping
    sources: Mapping = field(default_factory=lambda: MappingProxyType({}), compare=False)

    @property
    def c_ccs(self) -> float:
        """CCS mass fraction [-] (0 if none)."""
        return self.components.get("CCS", 0.0)

    @property
    def main_material(self) -> str:
        """The material of the largest mass fraction (the first such one in the table's order).

        It sets the formulation's length scale (the D50 of the probes, voxel-box shrink and front
        step) and the D of T* (Eq. 5.14).
        """
        return max(self.components, key=self.components.get)


def _component_map(path, key, raw, fld, known: Mapping | None) -> dict:
    if not isinstance(raw, dict) or not raw:
        fail(path, key, raw, "expected a table {MATERIAL = {value, unit, source}, ...}", "at least one material")
    out = {}
    for mat, q in raw.items():
        if known is not None and mat not in known:
            fail(path, f"{key}.{mat}", q, "unknown material", f"one of {sorted(known)}")
        out[mat] = parse_field(path, f"{key}.{mat}", q, fld)
    return out


def _formulation(path, name, raw, materials) -> Formulation:
    prefix = f"formulation.{name}"
    if not isinstance(raw, dict):
        fail(path, prefix, raw, "expected a table", "a [formulation.NAME] table")
    extra = {"components", "dem_particles"}
    for k in extra:
        if k not in raw:
            fail(path, f"{prefix}.{k}", None, "missing required key", "a table of materials")
    rec = _parse_record(path, prefix, {k: v for k, v in raw.items() if k not in extra}, FORMULATION_SCHEMA)
    comps = _component_map(path, f"{prefix}.components", raw["components"], FRACTION, materials)
    total = sum(q.value for q in comps.values())
    if abs(total - 1.0) > 1e-9:
        fail(
            path,
            f"{prefix}.components",
            {m: q.value for m, q in comps.items()},
            f"mass fractions sum to {total:.6g}",
            "a sum of 1 (100 %)",
        )
    counts = _component_map(path, f"{prefix}.dem_particles", raw["dem_particles"], COUNT, comps)
    sources = dict(rec.sources)
    sources.update({f"components.{m}": q.source for m, q in comps.items()})
    sources.update({f"dem_particles.{m}": q.source for m, q in counts.items()})
    return Formulation(
        name=name,
        description=rec.description,
        components=MappingProxyType({m: q.value for m, q in comps.items()}),
        pressure=rec.pressure,
        porosity=rec.porosity,
        experimental_porosity=rec.experimental_porosity,
        experimental_porosity_sd=rec.sd.get("experimental_porosity"),
        dem_particles=MappingProxyType({m: int(q.value) for m, q in counts.items()}),
        sources=MappingProxyType(sources),
    )


@lru_cache(maxsize=None)
def _formulations_cached(path: Path) -> tuple:
    data = _read(path)
    _no_unknown(path, data, {"formulation", "tablet", "doe"})
    materials = load_materials()
    forms = {n: _formulation(path, n, raw, materials) for n, raw in _section(path, data, "formulation").items()}
    tablets = _section(path, data, "tablet")
    _no_unknown(path, tablets, {"experimental", "simulated"}, "tablet.")
    tabs = {
        n: _parse_record(path, f"tablet.{n}", _section(path, tablets, n), TABLET_SCHEMA)
        for n in ("experimental", "simulated")
    }
    does = {n: _parse_record(path, f"doe.{n}", raw, DOE_SCHEMA) for n, raw in _section(path, data, "doe").items()}
    return MappingProxyType(forms), MappingProxyType(tabs), MappingProxyType(does)


def load_formulations(path: str | Path | None = None) -> Mapping[str, Formulation]:
    """All formulations (Table 5.3) by name, e.g. ``"PH101_e15"``, ``"PH101_CCS5"`` (with that of an active
    formulation file, :func:`use_formulation_file`)."""
    forms = _formulations_cached(Path(path or FORMULATIONS_FILE).resolve())[0]
    if _ACTIVE and path is None:
        return _overlay_mapping(forms, {_ACTIVE[0].formulation.name: _ACTIVE[0].formulation})
    return forms


def load_formulation(name: str, path: str | Path | None = None) -> Formulation:
    """One formulation by name."""
    forms = load_formulations(path)
    if name not in forms:
        raise ParameterError(f"{path or FORMULATIONS_FILE}: unknown formulation {name!r}; known: {sorted(forms)}")
    return forms[name]


def load_tablets(path: str | Path | None = None) -> Mapping[str, Record]:
    """Tablet geometry: ``{"experimental": ..., "simulated": ...}`` with diameter and thickness [m]."""
    return _formulations_cached(Path(path or FORMULATIONS_FILE).resolve())[1]


def load_doe(name: str = "thesis", path: str | Path | None = None) -> Record:
    """A design-of-experiments grid (Table 6.3): levels of ``porosity`` and ``c_ccs`` [-]."""
    does = _formulations_cached(Path(path or FORMULATIONS_FILE).resolve())[2]
    if name not in does:
        raise ParameterError(f"{path or FORMULATIONS_FILE}: unknown DoE {name!r}; known: {sorted(does)}")
    return does[name]


# --------------------------------------------------------------------------- a formulation file of the user's
# One formulation with its own materials, DEM and liquid data, in a TOML file outside the repository
# (docs/formulations.md).  use_formulation_file() validates it and lays it over the library for the rest of
# the process: load_formulations(), load_materials(), load_dem() and load_liquid() (default paths) then see
# its entries beside the library's, so every driver takes it by name.

USER_FORMULATION_SCHEMA = {
    "name": Field("text", required=False),
    "description": Field("text", required=False),
    "pressure": positive("pressure", required=False),
    "porosity": Field("fraction", lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    "experimental_porosity": Field("fraction", lo=0.0, hi=1.0, lo_open=True, hi_open=True, required=False),
}
FILLER_SCHEMA = {
    "description": Field("text", required=False),
    "d50": positive("length"),
    "true_density": positive("density"),
    "d10": positive("length", required=False),
    "d90": positive("length", required=False),
    "s50": Field("dimensionless", lo=0.0, hi=1.0, lo_open=True, required=False),
    "friction_angle": Field("angle", lo=0.0, hi=math.pi / 2, required=False),
}
USER_DEM_SCHEMA = {
    "friction_angle": Field("angle", lo=0.0, hi=math.pi / 2, required=False),
    "dem_d50": positive("length", required=False),
    "r_rel_fuzz": _frac(lo=0.0, hi=1.0, hi_open=True, required=False),
    # the material's own Luding contact law (Table 5.5's keys); what is not given is the set's (dem_params)
    "k1": positive("stiffness", required=False),
    "kp": positive("stiffness", required=False),
    "kc_over_k1": _frac(lo=0.0, required=False),
    "phi_f": _frac(lo=0.0, hi=1.0, lo_open=True, required=False),
}
USER_LUDING_KEYS = ("k1", "kp", "kc_over_k1", "phi_f")
DEFAULT_DEM_MATERIAL = "PH101"
"""Whose DEM data a material without its own takes (friction angle, size spread): the thesis fitted its one
Luding set and measured its angle of repose for PH101 (Table 5.5)."""
THESIS_DEM_MATERIALS = ("PH101", "CCS")
"""Materials the thesis's DEM was set up for (Tables 5.2, 5.5); any other takes PH101's contact law."""


@dataclass(frozen=True)
class FormulationFile:
    """A user's formulation file, validated (:func:`use_formulation_file`).

    Attributes
    ----------
    path : Path
        The file (absolute).
    files : Mapping[str, str]
        SHA-256 of the file and of every material file it names, by absolute path.
    formulation : Formulation
    materials : Mapping[str, Material]
        Every material of the formulation, with the DEM data the drivers need filled in.
    psd : Mapping[str, Record]
        ``dem_d50``, ``r_rel_fuzz`` of the materials the library has no ``[psd.<material>]`` for.
    power_law, z : Mapping[str, Record]
        The formulation's front (``a``, ``b``; ``z``, ``rmse``), if the file gives it.
    luding : Mapping[str, Mapping[str, Quantity]]
        Per material, the Luding parameters the file gives (``k1``, ``kp``, ``kc_over_k1``, ``phi_f``), laid over
        the named set by :func:`luding_parameters`.
    warnings : tuple of str
        What was not given and what was used instead; written to logs, manifests and reports.
    run : Mapping
        The ``[run]`` table as written: compaction and disintegration parameters of ``python -m tablet``
        (checked there, against the drivers' declarations, before anything runs).
    """

    path: Path
    files: Mapping
    formulation: Formulation
    materials: Mapping
    psd: Mapping
    power_law: Mapping
    z: Mapping
    warnings: tuple
    run: Mapping = field(default_factory=lambda: MappingProxyType({}))
    luding: Mapping = field(default_factory=lambda: MappingProxyType({}))


_ACTIVE: list = []  # the formulation file laid over the library (at most one per process)


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _percent_map(path, key, raw) -> dict:
    """``{MATERIAL: 95, ...}`` (%w/w) or ``{MATERIAL: {value, unit, source}}``, as fractions summing to 1."""
    if not isinstance(raw, dict) or not raw:
        fail(path, key, raw, "expected a table of mass fractions", "{MATERIAL = percent, ...}, at least one")
    out = {}
    for mat, q in raw.items():
        if isinstance(q, bool) or not isinstance(q, (int, float, dict)):
            fail(path, f"{key}.{mat}", q, "expected a number in %w/w", "a number in (0, 100]")
        if isinstance(q, dict):
            out[mat] = parse_field(path, f"{key}.{mat}", q, FRACTION).value
        else:
            if not 0 < q <= 100:
                fail(path, f"{key}.{mat}", q, "mass fraction out of range", "a number in (0, 100] (%w/w)")
            out[mat] = q / 100.0
    total = sum(out.values())
    if abs(total - 1.0) > 1e-6:
        fail(path, key, {m: round(100 * v, 6) for m, v in out.items()}, f"sums to {100 * total:.6g} %", "100 %")
    return out


def _user_material(path: Path, name: str, raw, warnings: list) -> Material:
    key = f"material.{name}"
    if not isinstance(raw, dict):
        fail(path, key, raw, "expected a table", "a table of material keys, 'file = ...' or 'swelling = false'")
    if "file" in raw:  # a characterised material: the [material.X] table swelling.characterise writes
        extra = set(raw) - {"file"}
        if extra:
            fail(path, f"{key}.{sorted(extra)[0]}", raw[sorted(extra)[0]], "unknown key beside 'file'", "file only")
        ref = (path.parent / str(raw["file"])).resolve()
        if not ref.is_file():
            fail(path, f"{key}.file", raw["file"], f"no such file ({ref})", "a material.toml of swelling.characterise")
        tables = _section(ref, _read(ref), "material")
        if len(tables) != 1:
            fail(ref, "material", sorted(tables), "expected exactly one [material.NAME] table", "one material")
        (inner,) = tables.values()
        return _material(ref, name, inner)
    if raw.get("swelling", True) is False:  # a filler: no liquid uptake (q_max = 1)
        rec = parse_table(path, key, {k: v for k, v in raw.items() if k != "swelling"}, FILLER_SCHEMA)
        if rec["s50"] is None:
            warnings.append(f"{name}: no circularity s50 given; 1 (a sphere) recorded")
        lib = _materials_cached(MATERIALS_FILE)[0]
        return Material(
            name=name,
            description=rec["description"] or f"{name} (non-swelling, from {path.name})",
            d50=rec["d50"].value,
            s50=rec["s50"].value if rec["s50"] else 1.0,
            true_density=rec["true_density"].value,
            q_max=1.0,
            diffusivity=lib[DEFAULT_DEM_MATERIAL].diffusivity,  # never used: at q_max = 1 nothing is absorbed
            delta_r_max=0.0,
            rmse=0.0,
            d10=rec["d10"].value if rec["d10"] else None,
            d90=rec["d90"].value if rec["d90"] else None,
            friction_angle=rec["friction_angle"].value if rec["friction_angle"] else None,
            sources=MappingProxyType({k: q.source for k, q in rec.items() if isinstance(q, Quantity)}),
        )
    if "swelling" in raw and raw["swelling"] is not True:
        fail(path, f"{key}.swelling", raw["swelling"], "expected true or false", "true, false")
    return _material(path, name, {k: v for k, v in raw.items() if k != "swelling"})


def _calibration_table(path: Path, key: str, ref_raw, files: dict, table: str):
    """The file a formulation file's ``liquid.<key>`` names (relative to it), hashed into ``files``, and its
    ``[table]``."""
    ref = (path.parent / str(ref_raw)).resolve()
    if not ref.is_file():
        fail(path, f"liquid.{key}", ref_raw, f"no such file ({ref})", "a .z.toml of python -m analysis.calibrate_z")
    files[str(ref)] = _sha256(ref)
    return ref, _read(ref).get(table, {})


def _z_from_file(path: Path, ref_raw, files: dict) -> Record:
    ref, z = _calibration_table(path, "z_file", ref_raw, files, "z")
    if not isinstance(z, dict) or not isinstance(z.get("value"), (int, float)) or not z["value"] > 0:
        fail(ref, "z.value", z.get("value") if isinstance(z, dict) else z, "no positive z", "a calibrate_z output")
    src = f"{ref.name}: section 6.3.1 calibration of {z.get('curve', '?')} on {z.get('compact', '?')}"
    return _record("z", {"z": Quantity(float(z["value"]), src, unit="1"), "rmse": Quantity(0.0, src, unit="m")})


def _power_law_from_file(path: Path, ref_raw, files: dict) -> Record:
    """``L = a t^b`` fitted to a measured curve by ``python -m analysis.calibrate_z`` (its ``[power_law]``)."""
    ref, pl = _calibration_table(path, "power_law_file", ref_raw, files, "power_law")
    ok = isinstance(pl, dict) and all(isinstance(pl.get(k), (int, float)) and pl[k] > 0 for k in ("a", "b"))
    if not ok:
        fail(ref, "power_law", pl, "no positive a and b", "the [power_law] table python -m analysis.calibrate_z writes")
    src = (
        f"{ref.name}: least-squares fit of the measured curve "
        f"(95 % a {pl.get('a_interval_95')} mm s^-b, b {pl.get('b_interval_95')})"
    )
    return _record(
        "power_law",
        {"a": Quantity(1e-3 * float(pl["a"]), src, unit="mm s^-b"), "b": Quantity(float(pl["b"]), src, unit="1")},
    )


def load_formulation_file(path) -> FormulationFile:
    """Read and validate a user's formulation file (without laying it over the library)."""
    path = Path(path).resolve()
    if not path.is_file():
        raise ParameterError(f"{path}: no such formulation file; allowed: a TOML file (docs/formulations.md)")
    data = _read(path)
    _no_unknown(path, data, {"formulation", "material", "dem", "liquid", "run"})
    run = data.get("run", {})
    if not isinstance(run, dict):
        fail(path, "run", run, "expected a table", "a [run] table of run parameters")
    raw = _section(path, data, "formulation")
    if "components" not in raw:
        fail(path, "formulation.components", None, "missing required key", "{MATERIAL = percent, ...}")
    comps = _percent_map(path, "formulation.components", raw["components"])
    rec = parse_table(path, "formulation", {k: v for k, v in raw.items() if k != "components"}, USER_FORMULATION_SCHEMA)
    name = rec["name"] or path.stem
    library = _materials_cached(MATERIALS_FILE)[0]  # the library's own (not an active file's)
    forms = _formulations_cached(FORMULATIONS_FILE)[0]
    if name in forms:
        fail(path, "formulation.name", name, "the name of a library formulation", f"a name not in {sorted(forms)}")
    warnings: list[str] = []
    files = {str(path): _sha256(path)}
    own = _section(path, data, "material", required=False)
    materials = {}
    for mname, mraw in own.items():
        if mname in library:
            fail(path, f"material.{mname}", "...", "a library material's name", f"a name not in {sorted(library)}")
        materials[mname] = _user_material(path, mname, mraw, warnings)
        if isinstance(mraw, dict) and "file" in mraw:
            ref = (path.parent / str(mraw["file"])).resolve()
            files[str(ref)] = _sha256(ref)
    for m in comps:
        if m not in materials and m not in library:
            fail(
                path,
                f"formulation.components.{m}",
                100 * comps[m],
                "unknown material",
                f"a material of params/materials.toml ({', '.join(sorted(library))}) or a [material.{m}] table",
            )
        if m not in materials:
            materials[m] = library[m]
    materials = {m: materials[m] for m in comps}
    dem_raw = _section(path, data, "dem", required=False)
    for m in dem_raw:
        if m not in comps:
            fail(path, f"dem.{m}", "...", "not a component of the formulation", f"one of {sorted(comps)}")
    dem_lib = _dem_cached(DEM_FILE)
    ref_mat, ref_psd = library[DEFAULT_DEM_MATERIAL], dem_lib.psd[DEFAULT_DEM_MATERIAL]
    psd, luding = {}, {}
    for m in comps:
        d = parse_table(path, f"dem.{m}", dem_raw.get(m, {}), USER_DEM_SCHEMA)
        mat = materials[m]
        if d["friction_angle"] is not None:
            mat = _replace_material(mat, friction_angle=d["friction_angle"].value)
        elif mat.friction_angle is None:
            mat = _replace_material(mat, friction_angle=ref_mat.friction_angle)
            warnings.append(
                f"{m}: no friction angle measured; {DEFAULT_DEM_MATERIAL}'s {ref_mat.friction_angle:g} rad "
                "(Table 5.5) used"
            )
        materials[m] = mat
        if m not in dem_lib.psd or d["dem_d50"] is not None or d["r_rel_fuzz"] is not None:
            base = dem_lib.psd[m] if m in dem_lib.psd else None
            d50 = d["dem_d50"].value if d["dem_d50"] else (base.dem_d50 if base else mat.d50)
            if d["r_rel_fuzz"] is not None:
                fuzz = d["r_rel_fuzz"].value
            elif base is not None:
                fuzz = base.r_rel_fuzz
            else:
                fuzz = ref_psd.r_rel_fuzz
                warnings.append(
                    f"{m}: no DEM size spread given; uniform radii of D50 {1e6 * d50:.0f} um +- "
                    f"{100 * fuzz:g} % ({DEFAULT_DEM_MATERIAL}'s spread of the thesis's packings) used"
                )
            psd[m] = _record(
                f"psd.{m}",
                {"dem_d50": Quantity(d50, str(path), unit="m"), "r_rel_fuzz": Quantity(fuzz, str(path), unit="1")},
            )
        own_luding = {k: d[k] for k in USER_LUDING_KEYS if d[k] is not None}
        if own_luding:
            luding[m] = MappingProxyType(own_luding)
        missing = [k for k in USER_LUDING_KEYS if k not in own_luding]
        if m not in THESIS_DEM_MATERIALS and len(missing) == len(USER_LUDING_KEYS):
            warnings.append(
                f"DEM parameters of {m} not calibrated: {DEFAULT_DEM_MATERIAL}'s Luding set (Table 5.5) used"
            )
        elif m not in THESIS_DEM_MATERIALS and missing:
            warnings.append(
                f"DEM parameters of {m}: {', '.join(own_luding)} from the file; {', '.join(missing)} "
                f"{DEFAULT_DEM_MATERIAL}'s (Table 5.5)"
            )
    liq = data.get("liquid", {})
    _no_unknown(path, liq, {"power_law", "power_law_file", "z", "z_file"}, "liquid.")
    power_law, z = {}, {}
    if "power_law" in liq and "power_law_file" in liq:
        fail(path, "liquid.power_law", "...", "given twice (power_law and power_law_file)", "one of them")
    if "power_law" in liq:
        power_law[name] = _parse_record(path, "liquid.power_law", liq["power_law"], POWER_LAW_SCHEMA)
    elif "power_law_file" in liq:
        power_law[name] = _power_law_from_file(path, liq["power_law_file"], files)
    if "z" in liq and "z_file" in liq:
        fail(path, "liquid.z", liq["z"], "given twice (z and z_file)", "one of z, z_file")
    if "z" in liq:
        zq = parse_field(path, "liquid.z", liq["z"], positive("dimensionless"))
        z[name] = _record("z", {"z": zq, "rmse": Quantity(0.0, zq.source, unit="m")})
    elif "z_file" in liq:
        z[name] = _z_from_file(path, liq["z_file"], files)
    eps = rec["porosity"].value
    form = Formulation(
        name=name,
        description=rec["description"] or f"{name} ({path.name})",
        components=MappingProxyType(comps),
        pressure=rec["pressure"].value if rec["pressure"] else math.nan,  # none: python -m tablet searches it
        porosity=eps,
        experimental_porosity=rec["experimental_porosity"].value if rec["experimental_porosity"] else eps,
        experimental_porosity_sd=None,
        dem_particles=MappingProxyType({}),
        sources=MappingProxyType({k: q.source for k, q in rec.items() if isinstance(q, Quantity)}),
    )
    return FormulationFile(
        path=path,
        files=MappingProxyType(files),
        formulation=form,
        materials=MappingProxyType(materials),
        psd=MappingProxyType(psd),
        power_law=MappingProxyType(power_law),
        z=MappingProxyType(z),
        warnings=tuple(warnings),
        run=MappingProxyType(dict(run)),
        luding=MappingProxyType(luding),
    )


def _replace_material(mat: Material, **kw) -> Material:
    from dataclasses import replace

    return replace(mat, **kw)


def use_formulation_file(path, expect: Mapping | None = None) -> FormulationFile:
    """Validate a user's formulation file and lay it over the library for the rest of the process.

    ``expect`` (absolute path -> SHA-256, as :attr:`FormulationFile.files` and a run's manifest record them):
    refuse the file if it or a material file it names changed since.
    """
    ff = load_formulation_file(path)
    if expect:
        changed = [p for p, h in expect.items() if ff.files.get(p) != h]
        if changed:
            raise ParameterError(
                f"{changed[0]}: changed since the run that used it (SHA-256 differs); allowed: the file as it was "
                "(or compact again)"
            )
    if _ACTIVE and _ACTIVE[0].path != ff.path:
        raise ParameterError(f"{ff.path}: a second formulation file in one process (first: {_ACTIVE[0].path})")
    _ACTIVE[:] = [ff]
    return ff


def active_formulation_file() -> FormulationFile | None:
    """The formulation file laid over the library in this process, if any."""
    return _ACTIVE[0] if _ACTIVE else None


def _overlay_mapping(base: Mapping, extra: Mapping) -> Mapping:
    return MappingProxyType({**base, **extra}) if extra else base


def clear_formulation_file() -> None:
    """Lift the formulation file off the library (tests; a driver keeps one for its whole process)."""
    _ACTIVE.clear()
