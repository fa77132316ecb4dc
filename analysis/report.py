"""A per-run HTML report a formulator can read: manifest, key numbers, every figure (``make report RUN=...``).

``python -m analysis.report runs/a [runs/b ...] [--out report.html]`` analyses
each disintegration run (:func:`analysis.run_analysis.analyse_run`), draws the
figures (:mod:`analysis.figures`) into ``<run>/analysis/`` and writes
``<run>/report.html``; with several runs one comparison report goes to the
first run's folder (or ``--out``): the time-series figures, PSDs and compaction
curves of all runs overlaid, then a section per run with its manifest, key
numbers and the figures that cannot be overlaid (maps, profiles, Fig. 5.13,
fragment sizes).  A compaction run folder gets its manifest and
compression curve.

The page is a single static file: images are embedded as base64 PNG by default
(``--link-images`` references them by relative path instead), there is no
JavaScript library, font or style sheet from the network; it opens from disk.
A small inline script records, on page load, how many images decoded
(``<body data-images-loaded=... data-images-total=...>``), which the tests
read back from headless Chromium.

Reusable pieces (also for the DoE and disintegration code): :func:`table_html`,
:func:`mapping_table_html`, :func:`figure_html`, :func:`section_html`,
:func:`page`, :func:`key_numbers_table`, :func:`build_report`.
"""

from __future__ import annotations

import argparse
import base64
import html
import json
import os
import sys
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd

from runfolder import runs
from runfolder.files import write_text
from runfolder.manifest import manifest_problem

from . import figures
from .run_analysis import AnalysisOptions, analyse_run
from .summary import KEY_NUMBERS, run_summary

CSS = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1200px; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: .9em; color: #555; } .note { color: #666; font-size: .9em; }
details summary { cursor: pointer; color: #335; }
"""

IMAGE_CHECK = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (im) { return im.complete && im.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images-total', String(imgs.length));
  document.body.setAttribute('data-images-loaded', String(ok));
});
"""


# --------------------------------------------------------------------------- building blocks


def esc(x) -> str:
    """HTML-escaped text of ``x``."""
    return html.escape(str(x), quote=True)


def _cell(v, float_fmt) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return '<td class="num">&ndash;</td>'
    if isinstance(v, (bool, np.bool_)):
        return f"<td>{esc(v)}</td>"
    if isinstance(v, (int, np.integer)):
        return f'<td class="num">{int(v)}</td>'
    if isinstance(v, (float, np.floating)):
        return f'<td class="num">{esc(float_fmt.format(float(v)))}</td>'
    if isinstance(v, (list, tuple, dict)):
        return f"<td>{esc(json.dumps(v, default=str))}</td>"
    return f"<td>{esc(v)}</td>"


def table_html(df: pd.DataFrame, caption=None, float_fmt="{:.4g}", index=False) -> str:
    """A pandas table as an HTML ``<table>`` (numbers right-aligned, NaN/None as a dash)."""
    d = df.reset_index() if index else df
    head = "".join(f"<th>{esc(c)}</th>" for c in d.columns)
    body = "".join(
        "<tr>" + "".join(_cell(v, float_fmt) for v in row) + "</tr>" for row in d.itertuples(index=False, name=None)
    )
    cap = f"<caption>{esc(caption)}</caption>" if caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def flatten(d: dict, prefix="") -> dict:
    """Nested dict to ``{"a.b.c": value}``."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def mapping_table_html(mapping: dict, caption=None, float_fmt="{:.6g}") -> str:
    """A (nested) dict as a two-column key/value table, nested keys dotted."""
    flat = flatten(mapping)
    return table_html(pd.DataFrame({"key": list(flat), "value": list(flat.values())}), caption, float_fmt)


def figure_html(path, caption=None, base_dir=None, embed=True, alt=None) -> str:
    """An ``<img>`` in a ``<figure>``: embedded as base64 PNG, or linked relative to ``base_dir``."""
    path = Path(path)
    if embed:
        src = "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")
    else:
        src = Path(os.path.relpath(path, base_dir or Path.cwd())).as_posix()
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return f'<figure><img src="{esc(src)}" alt="{esc(alt or caption or path.stem)}">{cap}</figure>'


def section_html(title, *parts, level=2, anchor=None) -> str:
    """A heading followed by HTML parts."""
    a = f' id="{esc(anchor)}"' if anchor else ""
    return f"<section{a}><h{level}>{esc(title)}</h{level}>\n" + "\n".join(p for p in parts if p) + "\n</section>"


def note_html(text) -> str:
    """A grey explanatory paragraph."""
    return f'<p class="note">{esc(text)}</p>'


def page(title, sections, subtitle=None) -> str:
    """A complete, self-contained HTML page (inline CSS, the image-load check, no network)."""
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    sub = f"<p>{esc(subtitle)}</p>" if subtitle else ""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{esc(title)}</title><style>{CSS}</style></head>\n<body>\n"
        f'<h1>{esc(title)}</h1>{sub}<p class="note">generated {esc(stamp)} by analysis.report</p>\n'
        + "\n".join(sections)
        + f"\n<script>{IMAGE_CHECK}</script>\n</body></html>\n"
    )


def key_numbers_table(summaries: dict) -> str:
    """The key numbers of one or more runs (rows: quantities with units; columns: runs)."""
    rows = []
    for key, (text, unit) in KEY_NUMBERS.items():
        row = {"quantity": text, "unit": unit}
        for name, s in summaries.items():
            v = s.get(key)
            row[name] = "never" if v is None and key in ("time_to_50pct_released_s", "disintegration_time_s") else v
        rows.append(row)
    return table_html(pd.DataFrame(rows), float_fmt="{:.4g}")


# --------------------------------------------------------------------------- per run


def _power_law(formulation):
    if not formulation:
        return None
    import liquid
    import params

    rec = params.load_liquid().power_law.get(formulation)
    return liquid.PowerLaw(rec.values["a"], rec.values["b"]) if rec is not None else None


def _formulation(man: dict):
    comp = man.get("compaction") if isinstance(man.get("compaction"), dict) else {}
    return (man.get("parameters") or {}).get("formulation") or comp.get("formulation")


#: Figures of a run that a comparison report overlays for all runs (not repeated per run there).
OVERLAID = frozenset(
    {"swelling", "porosity_force", "front", "pc", "k", "released", "psd", "mean_pore", "ps_depth", "compaction"}
)


def run_figures(run, analysis, out_dir=None, skip=()) -> list[tuple[str, Path, str]]:
    """Draw the figures of one analysed disintegration run; ``[(title, png, caption), ...]``.

    Parameters
    ----------
    run : path-like
        Run folder.
    analysis : RunAnalysis
        Its :func:`analysis.run_analysis.analyse_run` result.
    out_dir : path-like, optional
        Where the PNGs go (default ``<run>/analysis``).
    skip : collection of str
        Figure keys not to draw (e.g. :data:`OVERLAID` in a comparison report).
    """
    run = Path(run)
    out = Path(out_dir or run / runs.ANALYSIS_DIR)
    name = run.name
    ts = runs.load_timeseries(run)
    law = _power_law(_formulation(runs.load_manifest(run)))
    depth = analysis.ps_ratio_depth
    has = lambda col: len(depth) and np.isfinite(depth[col].to_numpy(float)).any()  # noqa: E731
    times = dict(zip(analysis.key_times["label"], analysis.key_times["time_s"]))
    cdir = runs.compaction_folder(run)
    voxel_um = (analysis.voxel_size or 0) * 1e6
    # key, title, caption, available, drawer(path)
    plan = [
        (
            "swelling",
            "Normalised swelling",
            "Swelling / its maximum against T* = t D / H0^2 (Fig. 5.7 / 6.9).",
            True,
            lambda p: figures.normalised_swelling({name: ts}, p),
        ),
        (
            "porosity_force",
            "Porosity and force",
            (
                "Voxel porosity of the tablet and the wetted volume (driver), central-cuboid porosity "
                "at the snapshots, interparticle force (Fig. 5.8)."
            ),
            True,
            lambda p: figures.porosity_and_force({name: ts}, p, {name: analysis.cuboid_porosity}),
        ),
        (
            "front",
            "Liquid front",
            "Penetration depth L against time with the experimental power law of Table 5.6 (Fig. 6.6).",
            True,
            lambda p: figures.front_depth({name: ts}, p, {name: law} if law else None),
        ),
        (
            "pc",
            "Capillary pressure",
            "P_c = gamma cos(theta) / r_c against L (Fig. 6.7).",
            True,
            lambda p: figures.capillary_pressure({name: ts}, p),
        ),
        (
            "k",
            "Permeability",
            "Modified Carman-Kozeny permeability of the wetted volume (Fig. 6.8).",
            True,
            lambda p: figures.permeability({name: ts}, p),
        ),
        (
            "released",
            "Released fraction",
            "Particles without contacts, overall and per material.",
            True,
            lambda p: figures.released_fraction({name: ts}, p),
        ),
        (
            "break_up",
            "Break-up",
            "The largest fragment's and the carried-away share of the dry mass; each dot a fragment carried away "
            "(fragments.csv; detach = 'fragments', the wet-bond model's default). The disintegration time is the "
            "first time the largest fragment is below 10 % of the mass.",
            (run / "fragments.csv").is_file() and "largest_fragment_mass_fraction" in ts,
            lambda p: figures.break_up(ts, pd.read_csv(run / "fragments.csv"), p),
        ),
        (
            "fragments",
            "Fragment sizes",
            "Fragments of the contact graph at each snapshot (released particles are fragments of size 1).",
            len(analysis.fragments) > 0,
            lambda p: figures.fragment_sizes(analysis.fragments, p),
        ),
        (
            "psd",
            "Pore-size distributions",
            (
                "Inscribed radii of the triangulation cells (< 100 um) at t = 0, half-way to and at maximum swelling "
                "(Fig. 5.9)."
            ),
            len(analysis.psd) > 0,
            lambda p: figures.pore_size_distributions({name: analysis.psd}, p),
        ),
        (
            "maps",
            "Cumulative porosity maps",
            (
                "Void fraction of every voxel column of the central cuboid along x, y, z; "
                f"voxel {voxel_um:g} um (Fig. 5.10/5.11)."
            ),
            bool(analysis.maps),
            lambda p: figures.porosity_maps(analysis.maps, p, times),
        ),
        (
            "profiles",
            "Porosity profiles",
            "Porosity of each z slice of the central cuboid; dotted lines: the front.",
            analysis.porosity_profile is not None and len(analysis.porosity_profile) > 0,
            lambda p: figures.porosity_profiles(analysis.porosity_profile, p),
        ),
        (
            "mean_pore",
            "Mean pore size",
            "Mean inscribed radius of the cells behind and ahead of the front (Fig. 5.12a).",
            bool(has("mean_radius_wetted_m")),
            lambda p: figures.mean_pore_size({name: depth}, p),
        ),
        (
            "ps_depth",
            "PS/PS0 behind the front",
            "Mean size of the matched pores up to 0.2 mm behind the front over their size at t = 0 (Fig. 5.12b).",
            bool(has("ps_ratio")),
            lambda p: figures.ps_ratio_vs_depth({name: depth}, p),
        ),
        (
            "ps_height",
            "PS/PS0 against height",
            "Pores with initial radius < 30 um; black line: the liquid front (Fig. 5.13).",
            len(analysis.ps_ratio_height_pores) > 0,
            lambda p: figures.ps_ratio_vs_height(analysis.ps_ratio_height_pores, analysis.ps_ratio_height, p),
        ),
        (
            "compaction",
            "Compaction",
            f"Compression of the tablet this run started from ({cdir}).",
            cdir is not None,
            lambda p: figures.compaction_curve({cdir.name: runs.load_compaction(cdir)}, p),
        ),
    ]
    return [
        (title, Path(draw(out / f"fig_{key}.png")), caption)
        for key, title, caption, ok, draw in plan
        if ok and key not in skip
    ]


def _figure_block(figs, base_dir, embed) -> str:
    return "\n".join(section_html(t, figure_html(p, c, base_dir, embed), level=3) for t, p, c in figs)


def _data_links(analysis, base_dir) -> str:
    items = "".join(
        f'<li><a href="{esc(Path(os.path.relpath(f, base_dir)).as_posix())}">{esc(Path(f).name)}</a></li>'
        for f in analysis.files
    )
    return f"<details><summary>data tables (CSV)</summary><ul>{items}</ul></details>" if items else ""


def _compaction_section(run, base_dir, embed) -> str:
    run = Path(run)
    man = runs.load_manifest(run)
    fig = figures.compaction_curve(
        {run.name: runs.load_compaction(run)}, run / runs.ANALYSIS_DIR / "fig_compaction.png"
    )
    table = runs.load_compaction(run)
    empty = "pressure_reported_Pa" not in table or not table["pressure_reported_Pa"].notna().any()
    return section_html(
        f"Compaction run {run.name}",
        note_html("no compression profile was recorded in compaction.csv: the panels below are empty") if empty else "",
        figure_html(fig, "Compression profile (Fig. 5.5/5.6).", base_dir, embed),
        folded_html(f"manifest.json ({_count_leaves(man)} values)", mapping_table_html(man, "manifest.json")),
    )


def folded_html(summary, inner) -> str:
    """``inner`` behind a click (an HTML ``details`` element)."""
    return f"<details><summary>{html.escape(str(summary))}</summary>{inner}</details>"


def _count_leaves(obj) -> int:
    if isinstance(obj, dict):
        return sum(_count_leaves(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(_count_leaves(v) for v in obj) if obj else 1
    return 1


TIMESERIES_NEEDS = ("time_s", "swelling_m", "front_depth_m", "released_fraction")
"""Columns of ``timeseries.csv`` (docs/run_format.md) the report cannot do without (older runs lack some others,
which it skips)."""
COMPACTION_NEEDS = ("time_s", "phase")


def unreadable(run) -> str | None:
    """Why the report cannot read a run folder's table (missing, not CSV, columns missing), else ``None``."""
    kind = runs.run_kind(run)
    name, needs = (
        ("timeseries.csv", TIMESERIES_NEEDS) if kind == "disintegration" else ("compaction.csv", COMPACTION_NEEDS)
    )
    try:
        head = pd.read_csv(Path(run) / name, nrows=2)
    except FileNotFoundError:
        return f"{run}: no {name} (the {kind} run's table)"
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        return f"{run}/{name}: not a readable CSV table ({type(exc).__name__})"
    missing = [c for c in needs if c not in head.columns]
    if missing:
        return f"{run}/{name}: no column {missing[0]!r}; allowed: a table of docs/run_format.md"
    return None


def integrity_problem(run, man: dict) -> str | None:
    """Why a finished disintegration's files cannot be trusted as it published them, else ``None``: a file that
    does not match its manifest's checksum, or (manifests before checksums) a time series with other than one
    row per update or a last row cut short."""
    if not man:
        return None
    problem = manifest_problem(run, man)
    if problem:
        return f"{problem} (changed or damaged since the run published it)"
    updates = (man.get("results") or {}).get("updates")
    try:
        ts = pd.read_csv(Path(run) / "timeseries.csv")
    except (OSError, ValueError) as exc:
        return f"timeseries.csv cannot be read ({type(exc).__name__})"
    if isinstance(updates, int) and len(ts) != updates + 1:
        return f"timeseries.csv has {len(ts)} rows for the manifest's {updates} updates (truncated?)"
    if len(ts) > 1 and ts.iloc[-1].isna().sum() > ts.iloc[-2].isna().sum():
        return "the last row of timeseries.csv is cut short (truncated?)"
    return None


def build_report(run_dirs, out=None, options: AnalysisOptions = AnalysisOptions(), embed=True, lead=None) -> Path:
    """Analyse the runs, draw their figures and write one HTML report.

    Parameters
    ----------
    run_dirs : sequence of path-like
        Disintegration (or compaction) run folders.
    out : path-like, optional
        Report file; default ``<first run>/report.html``.
    options : AnalysisOptions
    embed : bool
        Embed the PNGs (self-contained page) or link them relatively.
    lead : (str, DataFrame, str), optional
        A table shown first, with its title and a note (a comparison's ranking).

    Returns
    -------
    Path
    """
    run_dirs = [Path(r) for r in run_dirs]
    if not run_dirs:
        raise ValueError("no run folder given")
    for r in run_dirs:
        if not r.is_dir():
            raise FileNotFoundError(f"{r}: not a run folder")
        if runs.run_kind(r) == "unknown":
            raise ValueError(
                f"{r}: not a run folder (no manifest.json, timeseries.csv or compaction.csv); "
                "allowed: a compaction or disintegration run folder (docs/run_format.md)"
            )
        problem = unreadable(r)
        if problem:
            raise ValueError(problem)
    out = Path(out) if out else run_dirs[0] / "report.html"
    base = out.parent
    dis = [r for r in run_dirs if runs.run_kind(r) == "disintegration"]
    analyses = {r.name: analyse_run(r, options) for r in dis}
    summaries = {r.name: run_summary(r) for r in dis}
    sections = []
    if lead is not None:
        sections.append(section_html(lead[0], table_html(lead[1]), note_html(lead[2])))
    if len(run_dirs) > 1 and dis:
        sections.append(_comparison_section(dis, analyses, summaries, base / runs.ANALYSIS_DIR, base, embed))
    for r in run_dirs:
        if r not in dis:
            if runs.run_kind(r) == "compaction":
                sections.append(_compaction_section(r, base, embed))
            else:
                sections.append(
                    section_html(
                        r.name,
                        note_html("not a run folder of docs/run_format.md (no timeseries.csv or compaction.csv)"),
                    )
                )
            continue
        a = analyses[r.name]
        figs = run_figures(r, a, skip=OVERLAID if len(run_dirs) > 1 and dis else ())
        man = runs.load_manifest(r)
        damaged = integrity_problem(r, man)
        if damaged:
            print(f"WARNING: {r}: {damaged}; the report shows what is there", file=sys.stderr)
        head = section_html(
            "Key numbers",
            key_numbers_table({r.name: summaries[r.name]}),
            note_html(
                "Initial porosity from the manifest (else the first tablet voxel porosity); "
                "T*_max = t_max D / H0^2 at the maximum "
                "front-face swelling; time to 50 % released interpolated between updates ('never' if not reached); "
                "PS/PS0: mean size of the pores up to 0.2 mm behind the front, matched to t = 0 by position."
            ),
            level=3,
        )
        ff_warnings = ((man or {}).get("formulation_file") or {}).get("warnings") or []
        parts = [
            note_html(f"WARNING: {damaged}; this report shows what is there.") if damaged else "",
            *(note_html(f"WARNING (formulation file): {w}") for w in ff_warnings),
            *(note_html(f"WARNING: {w}") for w in (man or {}).get("warnings") or []),
            head,
        ]
        parts.append(_figure_block(figs, base, embed))
        parts.append(_data_links(a, base))
        parts.append(  # last and folded: a hundred rows a formulator rarely needs first
            section_html(
                "Manifest",
                folded_html(f"manifest.json ({_count_leaves(man)} values)", mapping_table_html(man, "manifest.json"))
                if man
                else note_html("no manifest.json: the run has not finished"),
                level=3,
            )
        )
        sections.append(section_html(f"Run {r.name}", *parts, anchor=r.name))
    title = "Tablet disintegration report: " + ", ".join(r.name for r in run_dirs)
    write_text(out, page(title, sections, subtitle=" | ".join(str(r) for r in run_dirs)))
    return out


def _comparison_section(dis, analyses, summaries, fig_dir, base, embed) -> str:
    series = {r.name: runs.load_timeseries(r) for r in dis}
    laws = {r.name: _power_law(_formulation(runs.load_manifest(r))) for r in dis}
    laws = {k: v for k, v in laws.items() if v is not None}
    cub = {k: a.cuboid_porosity for k, a in analyses.items()}
    depth = {k: a.ps_ratio_depth for k, a in analyses.items() if len(a.ps_ratio_depth)}
    psd = {k: a.psd for k, a in analyses.items() if len(a.psd)}
    figs = [
        (
            "Normalised swelling",
            figures.normalised_swelling(series, fig_dir / "compare_swelling_tstar.png"),
            "Swelling / its maximum against T* (Fig. 5.7 / 6.9).",
        ),
        (
            "Liquid front",
            figures.front_depth(series, fig_dir / "compare_front_depth.png", laws),
            "L against t, dashed: Table 5.6 power laws (Fig. 6.6).",
        ),
        (
            "Capillary pressure",
            figures.capillary_pressure(series, fig_dir / "compare_capillary_pressure.png"),
            "P_c against L (Fig. 6.7).",
        ),
        ("Permeability", figures.permeability(series, fig_dir / "compare_permeability.png"), "K against t (Fig. 6.8)."),
        (
            "Porosity and force",
            figures.porosity_and_force(series, fig_dir / "compare_porosity_force.png", cub),
            "Fig. 5.8.",
        ),
        (
            "Released fraction",
            figures.released_fraction(series, fig_dir / "compare_released_fraction.png"),
            "Particles without contacts.",
        ),
    ]
    if depth and any(np.isfinite(d["ps_ratio"].to_numpy(float)).any() for d in depth.values()):
        figs.append(
            (
                "PS/PS0 behind the front",
                figures.ps_ratio_vs_depth(depth, fig_dir / "compare_ps_ratio_depth.png"),
                "Fig. 5.12b.",
            )
        )
        figs.append(
            ("Mean pore size", figures.mean_pore_size(depth, fig_dir / "compare_mean_pore_size.png"), "Fig. 5.12a.")
        )
    if psd:
        figs.append(
            (
                "Pore-size distributions",
                figures.pore_size_distributions(psd, fig_dir / "compare_psd.png"),
                "Fig. 5.9, one row per run.",
            )
        )
    comp = {}
    for r in dis:
        c = runs.compaction_folder(r)
        if c is not None:
            comp[f"{r.name} ({c.name})"] = runs.load_compaction(c)
    if comp:
        figs.append(
            (
                "Compaction",
                figures.compaction_curve(comp, fig_dir / "compare_compaction.png"),
                "Compression profiles of the tablets the runs started from.",
            )
        )
    links = "".join(f'<li><a href="#{esc(r.name)}">{esc(r.name)}</a></li>' for r in dis)
    return section_html(
        f"Comparison of {len(dis)} runs",
        key_numbers_table(summaries),
        f"<ul>{links}</ul>",
        _figure_block(figs, base, embed),
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m analysis.report", description="HTML report of one or more run folders (docs/run_format.md)."
    )
    ap.add_argument("runs", nargs="+", type=Path, help="run folders; several -> one comparison report")
    ap.add_argument("--out", type=Path, help="report file (default <first run>/report.html)")
    ap.add_argument("--voxel-size", type=float, help="voxel edge [m] (default measures.voxels.DEFAULT_VOXEL_SIZE)")
    ap.add_argument("--no-voxels", action="store_true", help="skip the voxel image, maps and profiles")
    ap.add_argument(
        "--height-times", type=float, nargs="*", help="times [s] of the PS/PS0-vs-height figure (Fig. 5.13)"
    )
    ap.add_argument(
        "--link-images", action="store_true", help="reference the PNGs by relative path instead of embedding them"
    )
    args = ap.parse_args(argv)
    opts = AnalysisOptions(
        voxel_size=args.voxel_size,
        voxels=not args.no_voxels,
        height_times_s=tuple(args.height_times) if args.height_times else None,
    )
    try:
        path = build_report(args.runs, args.out, opts, embed=not args.link_images)
    except (FileNotFoundError, ValueError) as exc:
        print(f"ERROR: {exc}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
