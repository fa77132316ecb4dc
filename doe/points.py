"""The data model of a DoE: jobs, points and the expansion of a spec into points.

A **point** is one level combination; it is an ordered list of jobs, each a YADE
script with its parameters (compaction, then disintegration).  A compaction job
may carry a pressure *search* (:mod:`doe.pressure`): it is then run as attempts
``compaction_1``, ``compaction_2``, ... until the porosity is on target, and the
accepted attempt's folder becomes the disintegration's ``state``.

This module holds :class:`Job`, :class:`Point`, the point folder names
(:func:`point_id`), what a point's inputs are derived from (:func:`formulation_for`,
:func:`particle_counts`), :func:`expand` (spec -> points) and :func:`load_points`
(the points of a sweep folder's ``sweep.json``).  It does not read or write the
points' state (:mod:`doe.state`) nor run anything (:mod:`doe.runner`, :mod:`doe.sweep`).
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from params.schema import ParameterError

from . import pressure as pr
from .zfactor import resolve


@dataclass
class Job:
    """One YADE script run of a point.

    Attributes
    ----------
    name : str
        ``"compaction"`` or ``"disintegration"`` (folder name; attempts append ``_<k>``).
    script : str
        File in ``yade_scripts/``.
    params : dict
        ``readParamsFromTable`` parameters (SI), without ``out``.
    search : dict or None
        Pressure search: ``target`` [-], ``tolerance`` [-], ``max_compactions``,
        ``bounds`` [Pa], ``k`` [1/Pa], ``A`` [-], ``relation_source``, ``measure``.
    needs : dict
        Parameter -> name of an earlier job whose accepted folder it receives (``{"state": "compaction"}``).
    """

    name: str
    script: str
    params: dict
    search: dict | None = None
    needs: dict = field(default_factory=dict)


@dataclass
class Point:
    """One DoE point: its factor levels, derived inputs and jobs."""

    id: str
    factors: dict
    info: dict
    jobs: list

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Point":
        return cls(d["id"], d["factors"], d["info"], [Job(**j) for j in d["jobs"]])


def _pct(x: float) -> str:
    s = f"{100 * x:.4f}".rstrip("0").rstrip(".")
    return s.replace(".", "p")


def point_id(factors: dict, varying=("scheme", "seed")) -> str:
    """Folder name of a point, e.g. ``e15_c5`` (``_quasistatic``, ``_s2`` when scheme / seed vary); a blend of
    the general factors ``e15_SSG-5_PH102-10``."""
    if "c_dis" in factors:
        s = f"e{_pct(factors['eps0'])}_{factors['disintegrant']}-{_pct(factors['c_dis'])}"
        s += "".join(f"_{k[5:]}-{_pct(v)}" for k, v in factors.items() if k.startswith("frac_"))
    else:
        s = f"e{_pct(factors['eps0'])}_c{_pct(factors['c_ccs'])}"
    if "scheme" in factors and "scheme" in varying:
        s += f"_{factors['scheme']}"
    if "seed" in factors and "seed" in varying:
        s += f"_s{factors['seed']}"
    return s


# --------------------------------------------------------------------------- inputs of a point


def formulation_for(c_ccs: float, eps0: float) -> str:
    """The formulation of ``params/formulations.toml`` with CCS mass fraction ``c_ccs``.

    Several formulations share a composition (``PH101_e10/e15/e22``): the one whose
    nominal porosity is closest to ``eps0`` is taken (its name selects Table 6.4's z).

    Parameters
    ----------
    c_ccs : float
        CCS mass fraction [-].
    eps0 : float
        Target porosity [-].

    Raises
    ------
    params.ParameterError
        If no formulation has that CCS content.
    """
    import params

    forms = params.load_formulations()
    match = [f for f in forms.values() if abs(f.c_ccs - c_ccs) < 1e-9 and set(f.components) <= {"PH101", "CCS"}]
    if not match:
        have = sorted({round(100 * f.c_ccs, 6) for f in forms.values()})
        raise ParameterError(
            f"no PH101/CCS formulation with c_CCS = {100 * c_ccs:g} % (have {have} %); "
            "add one to params/formulations.toml"
        )
    return min(match, key=lambda f: (abs(f.porosity - eps0), f.name)).name


def _split_counts(weights: dict, total: int) -> dict:
    """Largest-remainder split of ``total`` spheres in the ratio ``weights`` (at least one each)."""
    s = sum(weights.values())
    raw = {m: total * w / s for m, w in weights.items()}
    out = {m: max(1, int(math.floor(v))) for m, v in raw.items()}
    rest = total - sum(out.values())
    for m in sorted(raw, key=lambda m: raw[m] - math.floor(raw[m]), reverse=True)[: max(rest, 0)]:
        out[m] += 1
    return out


def blend(levels: dict) -> dict:
    """Mass fractions [-] of a point of the general factors: the disintegrant, the ``fraction_pct`` materials,
    and the main material with the rest (components at 0 left out)."""
    comp = {levels["disintegrant"]: levels["c_dis"]}
    comp.update({k[5:]: v for k, v in levels.items() if k.startswith("frac_")})
    comp = {m: v for m, v in comp.items() if v > 0}
    comp[levels["main"]] = 1.0 - sum(comp.values())
    return comp


def blend_file(name: str, comp: dict, eps0: float, z: float | None, z_source: str) -> str:
    """A formulation file (docs/formulations.md) of a DoE blend: components, the target porosity, its z."""
    parts = ", ".join(f'"{m}" = {100 * v:.10g}' for m, v in comp.items())
    text = (
        f'# Written by the DoE for one point (doe/points.py).\n[formulation]\nname = "{name}"\n'
        f"components = {{ {parts} }}\n"
        f'porosity = {{ value = {100 * eps0:.10g}, unit = "%", source = "DoE target" }}\n'
    )
    if z is not None:
        text += f'[liquid]\nz = {{ value = {z:.10g}, unit = "1", source = "{z_source}" }}\n'
    return text


def blend_counts(comp: dict, eps0: float, scale: float = 1.0, total: int | None = None) -> dict:
    """:func:`particle_counts` of a blend of library materials."""
    import compaction
    import params

    mats = params.load_materials()
    full = compaction.particle_counts(
        comp, {m: mats[m].true_density for m in comp}, {m: params.dem_d50(m) / 2 for m in comp}, eps0
    )
    if total is not None:
        return _split_counts(full, total)
    return {m: max(1, int(round(n * scale))) for m, n in full.items()}


def particle_counts(formulation: str, eps0: float, scale: float = 1.0, total: int | None = None) -> dict:
    """Spheres per material of a DoE tablet: the Table 5.4 rule at ``eps0`` (Appendix A.2), scaled.

    Parameters
    ----------
    formulation : str
        Formulation name.
    eps0 : float
        Target porosity [-] (the thesis's counts follow the tablet's porosity).
    scale : float
        Fraction of the thesis counts (ignored when ``total`` is given).
    total : int, optional
        Fixed number of spheres, split in the same ratio.
    """
    import compaction
    import params

    form = params.load_formulation(formulation)
    mats = params.load_materials()
    dens = {m: mats[m].true_density for m in form.components}
    mean_r = {m: params.dem_d50(m) / 2 for m in form.components}
    full = compaction.particle_counts(form.components, dens, mean_r, eps0)
    if total is not None:
        return _split_counts(full, total)
    return {m: max(1, int(round(n * scale))) for m, n in full.items()}


# --------------------------------------------------------------------------- spec -> points


def expand(spec) -> list[Point]:
    """All points of the full-factorial design of ``spec``, in a fixed order (eps0, c_ccs, scheme, seed)."""
    f = spec.factors
    fracs = sorted(k for k in f if k.startswith("frac_"))
    names = [k for k in ("eps0", "c_ccs", "disintegrant", "c_dis", *fracs, "main", "scheme", "seed") if k in f]
    points = []
    for combo in itertools.product(*(f[k] for k in names)):
        levels = dict(zip(names, combo))
        eps0 = levels["eps0"]
        generated = "c_dis" in levels
        if generated:  # a blend of the general factors: a formulation file written into the point's folder
            mix = blend(levels)
            c = mix.get("CCS", 0.0)
            levels["c_ccs"] = c  # the CCS content (0 for another disintegrant), as Table 6.3's factor
            pid = point_id(levels, [k for k in ("scheme", "seed") if k in f and len(f[k]) > 1])
            form = f"doe_{pid}"
            counts = blend_counts(mix, eps0, spec.scale, spec.particles)
            comp = {"formulation_file": "formulation.toml", "n_particles": counts}
            covered = set(mix) <= {"PH101", "CCS"} and levels["main"] == "PH101"
            if spec.z["source"] != "given" and not covered:
                raise ValueError(
                    f"point {pid}: no z regression or table covers {'/'.join(sorted(mix))} (z.source = "
                    f"{spec.z['source']!r})"
                )
        else:
            c = levels["c_ccs"]
            form = formulation_for(c, eps0)
            counts = particle_counts(form, eps0, spec.scale, spec.particles)
            comp = {"formulation": form, "n_particles": counts}
        seed = levels.get("seed", spec.seed)
        comp.update(seed=seed, threads=spec.threads)
        if spec.die_radius is not None:
            comp["die_radius"] = spec.die_radius
        else:
            comp["scale"] = spec.scale
        comp.update(spec.compaction)
        rel = pr.family_relation(
            form if not generated else formulation_for(0.0, eps0),  # a blend: PH101's relation, as without data
            spec.pressure["prior"],
            sum(counts.values()),
            target=eps0,
        )
        search = {
            "target": eps0,
            "tolerance": spec.pressure["tolerance"],
            "max_compactions": spec.pressure["max_compactions"],
            "bounds": list(spec.pressure["bounds"]),
            "k": rel.k,
            "A": rel.A,
            "relation_source": rel.source,
            "measure": spec.pressure["porosity_measure"],
        }
        jobs = [Job("compaction", "compact.py", comp, search=search)]
        z, z_method = resolve(spec.z["source"], eps0, c, spec.z["value"])
        info = {
            "formulation": form,
            "particles": counts,
            "z": z,
            "z_method": z_method,
            "pressure_prior_Pa": float(rel.pressure_for(eps0)),
            "pressure_relation": rel.source,
        }
        if generated:
            # z goes to the disintegration job as given, not into the file: a spec's new z then reruns only that job
            info["formulation_toml"] = blend_file(form, mix, eps0, None, z_method)
            info["components"] = {m: round(v, 10) for m, v in mix.items()}
        if "disintegration" in spec.stages:
            dis = dict(spec.disintegration)
            dis.update({"z": z, "z_source": "given", "threads": spec.threads})
            if "scheme" in levels:
                dis["scheme"] = levels["scheme"]
            jobs.append(Job("disintegration", "disintegrate.py", dis, needs={"state": "compaction"}))
        varying = [k for k in ("scheme", "seed") if k in f and len(f[k]) > 1]
        points.append(Point(point_id(levels, varying), levels, info, jobs))
    return points


def load_points(out) -> list[Point]:
    """The points of an existing sweep folder (``sweep.json``)."""
    return [Point.from_dict(d) for d in json.loads((Path(out) / "sweep.json").read_text())["points"]]
