"""Validation of the parameter tables: quantities with units and provenance.

Every number in ``params/*.toml`` is an inline table::

    d50 = { value = 78, sd = 1, unit = "um", source = "Table 4.1" }

``value`` is a number (or a list of numbers), ``unit`` one of the units allowed
for the key's dimension (converted to SI on load), ``source`` where it comes
from (a thesis table or equation, or "Appendix A.2 script"); ``sd`` (standard
deviation, same unit) and ``note`` are optional.  Text fields are plain
strings.  Nothing is defaulted: a key the schema requires must be in the file,
and a key it does not know is an error.

Errors are :class:`ParameterError` and name the file, the key path, the value
and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

# SI factor of each accepted unit, grouped by dimension.
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "um": 1e-6},
    "density": {"kg/m^3": 1.0, "g/cm^3": 1e3},
    "diffusivity": {"m^2/s": 1.0, "um^2/s": 1e-12},
    "stiffness": {"N/m": 1.0},
    "damping_coefficient": {"N s/m": 1.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "time": {"s": 1.0},
    "pressure": {"Pa": 1.0, "MPa": 1e6},
    "viscosity": {"Pa s": 1.0, "mPa s": 1e-3},
    "surface_tension": {"N/m": 1.0},
    "speed": {"m/s": 1.0},
    "mass": {"kg": 1.0, "g": 1e-3, "mg": 1e-6},
    "fraction": {"1": 1.0, "%": 1e-2},
    "dimensionless": {"1": 1.0},
    "count": {"1": 1.0},
    "length_per_time_power": {"m s^-b": 1.0, "mm s^-b": 1e-3},
}


class ParameterError(ValueError):
    """A parameter file is malformed or a value is out of range."""


@dataclass(frozen=True)
class Range:
    """The allowed values of a number: the one range check of the project (TOML tables, run
    parameters, DoE specs).

    Parameters
    ----------
    lo, hi : float, optional
        Bounds; ``None`` for unbounded.
    lo_open, hi_open : bool
        Whether the bounds are excluded.
    integer : bool
        Whether the value must be a whole number.
    """

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False

    def text(self) -> str:
        """``number in (0, 0.5]``, ``integer in [1, 64]``."""
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        left = "(" if (self.lo is None or self.lo_open) else "["
        right = ")" if (self.hi is None or self.hi_open) else "]"
        return f"{'integer' if self.integer else 'number'} in {left}{lo}, {hi}{right}"

    def problem(self, v) -> str | None:
        """Why ``v`` is not allowed (``"expected a number"``, ``"out of range"``), or ``None``."""
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return "expected a number"
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return "out of range"
        if self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)):
            return "out of range"
        if self.integer and v != int(v):
            return "out of range"
        return None


@dataclass(frozen=True)
class Field:
    """One key of a table.

    Parameters
    ----------
    dim : str
        Dimension (a key of :data:`UNITS`), or ``"text"`` for a string.
    lo, hi : float, optional
        Allowed range in SI; ``None`` for unbounded.
    lo_open, hi_open : bool
        Whether the bounds are excluded.
    required : bool
        Whether the key must be present.
    integer : bool
        Whether the SI value must be an integer.
    many : bool
        Whether the value is a list of numbers (levels of a design); otherwise a list is an error.
    """

    dim: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    required: bool = True
    integer: bool = False
    many: bool = False

    @property
    def range(self) -> Range:
        return Range(self.lo, self.hi, self.lo_open, self.hi_open, self.integer)

    def range_text(self) -> str:
        return "a non-empty string" if self.dim == "text" else f"{self.range.text()} (SI)"

    def accepts(self, v: float) -> bool:
        return self.range.problem(v) is None


POSITIVE = dict(lo=0.0, lo_open=True)


def positive(dim: str, **kw) -> Field:
    """A strictly positive quantity."""
    return Field(dim, **POSITIVE, **kw)


@dataclass(frozen=True)
class Quantity:
    """A validated number in SI with its provenance."""

    value: float | tuple
    source: str
    sd: float | None = None
    unit: str = ""
    note: str = ""


def fail(path: Path | str, key: str, value, problem: str, allowed: str) -> None:
    """Raise a :class:`ParameterError` naming file, key, value and allowed range."""
    raise ParameterError(f"{path}: {key} = {value!r}: {problem}; allowed: {allowed}")


_QUANTITY_KEYS = {"value", "unit", "source", "sd", "note"}


def parse_field(path, key: str, raw, field: Field):
    """Validate one raw TOML value against ``field`` and return it in SI.

    Returns a :class:`Quantity` for numbers, ``str`` for text.
    """
    if field.dim == "text":
        if not isinstance(raw, str) or not raw.strip():
            fail(path, key, raw, "expected a text value", field.range_text())
        return raw
    if not isinstance(raw, dict):
        fail(
            path,
            key,
            raw,
            "expected an inline table {value, unit, source}",
            '{ value = <number>, unit = "...", source = "..." }',
        )
    unknown = set(raw) - _QUANTITY_KEYS
    if unknown:
        fail(path, key, raw, f"unknown key(s) {sorted(unknown)}", f"keys {sorted(_QUANTITY_KEYS)}")
    for k in ("value", "unit", "source"):
        if k not in raw:
            fail(path, key, raw, f"missing '{k}'", "value, unit and source are required")
    units = UNITS[field.dim]
    unit = raw["unit"]
    if not isinstance(unit, str) or unit not in units:
        fail(path, f"{key}.unit", unit, f"unit not valid for a {field.dim}", f"one of {sorted(units)}")
    source = raw["source"]
    if not isinstance(source, str) or not source.strip():
        fail(path, f"{key}.source", source, "every value needs its source", "a non-empty string")
    factor = units[unit]
    value = raw["value"]

    def convert(v, label):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            fail(path, label, v, "expected a number", field.range_text())
        si = float(v) * factor
        if not field.accepts(si):
            fail(path, label, v, f"out of range ({si:g} in SI)", field.range_text())
        return int(si) if field.integer else si

    if isinstance(value, list) != field.many:
        problem = "expected a list" if field.many else "expected one number, not a list"
        fail(path, f"{key}.value", value, problem, "a non-empty list of numbers" if field.many else field.range_text())
    if isinstance(value, list):
        if not value:
            fail(path, f"{key}.value", value, "empty list", "a number or a non-empty list of numbers")
        si_value = tuple(convert(v, f"{key}.value[{i}]") for i, v in enumerate(value))
    else:
        si_value = convert(value, f"{key}.value")
    sd = raw.get("sd")
    if sd is not None:
        if isinstance(sd, bool) or not isinstance(sd, (int, float)) or not sd >= 0:
            fail(path, f"{key}.sd", sd, "standard deviation must be a number >= 0", "number >= 0 (same unit as value)")
        sd = float(sd) * factor
    note = raw.get("note", "")
    if not isinstance(note, str):
        fail(path, f"{key}.note", note, "expected text", "a string")
    return Quantity(value=si_value, source=source, sd=sd, unit=unit, note=note)


def parse_table(path, prefix: str, raw, schema: dict[str, Field]) -> dict:
    """Validate a whole table against ``schema`` (unknown and missing keys are errors)."""
    if not isinstance(raw, dict):
        fail(path, prefix, raw, "expected a table", f"a table with keys {sorted(schema)}")
    unknown = set(raw) - set(schema)
    if unknown:
        k = sorted(unknown)[0]
        fail(path, f"{prefix}.{k}", raw[k], "unknown key", f"keys {sorted(schema)}")
    out = {}
    for k, field in schema.items():
        if k not in raw:
            if field.required:
                fail(path, f"{prefix}.{k}", None, "missing required key", field.range_text())
            out[k] = None
            continue
        out[k] = parse_field(path, f"{prefix}.{k}", raw[k], field)
    return out


# --------------------------------------------------------------------------- run parameters
# The parameters of a run (compaction/config.py, disintegration/config.py): each declared once, as a
# Param in a Declaration, with its default, kind, range, unit and meaning; the defaults, the config
# dataclass's fields and the checks of single values all follow from it (the HOOMD pattern).
# Checks that involve several parameters or the parameter tables stay in the config modules.


def bad_parameter(key, value, allowed, problem="out of range"):
    """Raise a :class:`ParameterError` ``key = value: problem; allowed: allowed``."""
    raise ParameterError(f"{key} = {value!r}: {problem}; allowed: {allowed}")


KINDS = ("number", "integer", "choice", "flag", "path", "value")


@dataclass(frozen=True)
class Param:
    """One run parameter.

    Parameters
    ----------
    default
        Value when the run does not give it; ``None`` means "derived" (from ``params/`` or other
        parameters, by the config module) and is then always accepted (as it is with ``allow_none``).
    kind : str
        ``"number"``, ``"integer"`` (with :class:`Range` ``lo``..``hi``), ``"choice"`` (one of
        ``choices``), ``"flag"`` (0/1/True/False), ``"path"`` (a string or path without NUL; ``""``
        where the default is ``""``) or ``"value"`` (checked by the config module).
    unit : str
        SI unit of the value (``""`` for dimensionless or text).
    doc : str
        What it sets.
    """

    default: object
    kind: str = "number"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    allow_none: bool = False
    unit: str = ""
    doc: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")

    @property
    def range(self) -> Range:
        return Range(self.lo, self.hi, self.lo_open, self.hi_open, self.kind == "integer")

    def check(self, key: str, v):
        """``v`` checked (int for integers, float for numbers, bool for flags); raises :class:`ParameterError`."""
        if v is None and (self.default is None or self.allow_none):
            return None
        if self.kind in ("number", "integer"):
            problem = self.range.problem(v)
            if problem == "expected a number":
                bad_parameter(key, v, "a finite number", problem)
            if problem:
                bad_parameter(key, v, self.range.text(), problem)
            return int(v) if self.kind == "integer" else float(v)
        if self.kind == "choice":
            if v not in self.choices:
                bad_parameter(key, v, f"one of {list(self.choices)}", "unknown value")
            return v
        if self.kind == "flag":
            if v in (0, 1, True, False) and not isinstance(v, float):
                return bool(v)
            bad_parameter(key, v, "0, 1, True or False", "expected a flag")
        if self.kind == "path":
            if not isinstance(v, (str, Path)) or "\x00" in str(v) or (str(v) == "" and self.default != ""):
                bad_parameter(key, v, "a path (text without NUL)", "expected a path")
            return str(v)
        return v


class Declaration:
    """The parameters of one kind of run, in order: ``Declaration(name=Param(...), ...)``."""

    def __init__(self, **declared: Param):
        self.params = dict(declared)

    @property
    def defaults(self) -> dict:
        """Every parameter's default (what ``readParamsFromTable`` is given)."""
        return {k: p.default for k, p in self.params.items()}

    def __iter__(self):
        return iter(self.params)

    def __getitem__(self, key) -> Param:
        return self.params[key]

    def check(self, raw: dict) -> dict:
        """All parameters: ``raw`` over the defaults, each value checked by its :class:`Param`.

        Raises
        ------
        ParameterError
            An unknown parameter, or a value outside its kind or range (the first in declaration order).
        """
        unknown = set(raw) - set(self.params)
        if unknown:
            k = sorted(unknown)[0]
            bad_parameter(k, raw[k], f"parameters {sorted(self.params)}", "unknown parameter")
        merged = {**self.defaults, **raw}
        return {k: p.check(k, merged[k]) for k, p in self.params.items()}

    def fields(self, types: dict | None = None) -> list[tuple]:
        """``(name, type)`` of every parameter, for ``dataclasses.make_dataclass``."""
        types = types or {}
        kind_type = {"number": float, "integer": int, "choice": str, "flag": bool, "path": str, "value": object}
        return [(k, types.get(k, kind_type[p.kind])) for k, p in self.params.items()]
