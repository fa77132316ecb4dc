"""The DoE report page: ``<sweep>/report.html``.

Contents: what was run (spec, counts per status), the Figure 6.10 maps, the results
table, the failed points with the tail of their logs, and a link to each point's run
report.  The page is built from the run report's pieces in :mod:`analysis.report`
(:func:`~analysis.report.page`, :func:`~analysis.report.section_html`,
:func:`~analysis.report.table_html`, :func:`~analysis.report.figure_html`,
:func:`~analysis.report.note_html`, and :func:`~analysis.report.build_report` for the
per-point reports), so it looks and behaves like a run report: one self-contained file
with the images embedded, no network.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from runfolder.files import write_text

SUMMARY_COLUMNS = [
    "point",
    "status",
    "eps0_target_pct",
    "c_ccs_pct",
    "scheme",
    "formulation",
    "particles",
    "z",
    "z_method",
    "pressure_MPa",
    "compactions",
    "eps0_pct",
    "eps0_error_pct",
    "t_max_s",
    "t_star_max",
    "swelling_max_um",
    "min_ps_over_ps0",
    "released_fraction_final",
    "time_to_50pct_released_s",
    "disintegration_time_s",
    "stop_reason",
    "wall_s",
]

MAP_CAPTION = (
    "Figure 6.10 analogue: (a) T*_max, (b) minimum PS/PS0 of the pores behind the liquid front, over c_CCS and eps0. "
    "Dots are simulated points (values printed), the colour between them is interpolated (doe.maps: Clough-Tocher "
    "cubic on the points' triangulation, nothing extrapolated beyond them); red crosses are failed points."
)


def _link(target: Path, base: Path, text: str) -> str:
    from analysis.report import esc

    return f'<a href="{esc(Path(os.path.relpath(target, base)).as_posix())}">{esc(text)}</a>'


def build_report(out, point_reports: bool = False, embed: bool = True) -> Path:
    """Write ``<out>/report.html`` from ``results.csv`` and the ``fig_6_10*.png`` maps.

    Parameters
    ----------
    out : path
        Sweep folder (after :func:`doe.collect.collect` and :func:`doe.maps.maps_for_sweep`).
    point_reports : bool
        Also build each completed point's run report (``analysis.report.build_report``,
        ``<point>/disintegration/report.html``) and link it; existing ones are linked anyway.
    embed : bool
        Embed the maps as base64 PNG (self-contained page) or link them.

    Returns
    -------
    Path
    """
    import pandas as pd

    from analysis import report as ar

    out = Path(out)
    df = pd.read_csv(out / "results.csv")
    sweep = json.loads((out / "sweep.json").read_text())
    counts = df.status.value_counts().to_dict()
    sections = []
    intro = (
        f"<p>Spec {ar.esc(sweep['spec'])} ({_link(out / 'spec.toml', out, 'copy')}), "
        f"stages {ar.esc(', '.join(sweep['stages']))}; "
        f"{len(df)} points: {ar.esc(', '.join(f'{n} {s}' for s, n in sorted(counts.items())))}. "
        f"Progress: {_link(out / 'progress.log', out, 'progress.log')}; "
        f"all columns: {_link(out / 'results.csv', out, 'results.csv')}"
        + (f"; failures: {_link(out / 'failures.csv', out, 'failures.csv')}" if (out / "failures.csv").exists() else "")
        + ".</p>"
    )
    sections.append(ar.section_html("Sweep", intro))
    maps = sorted(out.glob("fig_6_10*.png"))
    if maps:
        sections.append(
            ar.section_html(
                "Maps (Figure 6.10)", *[ar.figure_html(p, MAP_CAPTION, base_dir=out, embed=embed) for p in maps]
            )
        )
    cols = [c for c in SUMMARY_COLUMNS if c in df.columns] + [
        c for c in df.columns if c.startswith("released_fraction_at_")
    ]
    links = []
    for _, r in df.iterrows():
        rd = Path(str(r.get("run_dir", "")))
        rep = rd / "report.html"
        if point_reports and r.status == "done" and rd.name == "disintegration" and rd.is_dir():
            try:
                rep = Path(ar.build_report([rd]))
            except Exception as exc:  # noqa: BLE001 - one broken run report must not stop the page
                print(f"warning: run report of {r.point} failed: {type(exc).__name__}: {exc}")
        links.append(_link(rep, out, "run report") if rep.exists() else "")
    parts = [
        ar.table_html(df[cols]),
        ar.note_html(
            "eps0_pct: porosity reached (the targeted measure of the accepted compaction); "
            "compactions: attempts of the pressure "
            "search (doe/pressure.py: Heckel prior, then secant on the point's own compactions); "
            "z_method: Table 6.4, Table 6.5 "
            "or the section 6.3.1 regressions; T*_max and t_max from the disintegration manifest; min_ps_over_ps0 from "
            "analysis.summary (ps_source in results.csv)."
        ),
    ]
    if any(links):
        parts.append("<ul>" + "".join(f"<li>{ar.esc(p)}: {lk}</li>" for p, lk in zip(df.point, links) if lk) + "</ul>")
    sections.append(ar.section_html("Points", *parts))
    failed = df[df.status == "failed"]
    if len(failed):
        blocks = []
        for _, r in failed.iterrows():
            log = str(r.get("log", "") or "")
            if log in ("nan", "None"):
                log = ""
            try:
                tail = "\n".join(Path(log).read_text(errors="replace").splitlines()[-15:]) if log else ""
            except OSError:
                tail = ""
            head = (
                f"<p>{ar.esc(r.get('error', ''))}"
                + (f"; log {_link(Path(log), out, os.path.relpath(log, out))}" if log else "")
                + "</p>"
            )
            blocks.append(ar.section_html(str(r.point), head, f"<pre>{ar.esc(tail)}</pre>", level=3))
        sections.append(ar.section_html("Failed points", *blocks))
    html = ar.page(f"Virtual DoE '{sweep['name']}'", sections, subtitle=str(out))
    return write_text(out / "report.html", html)
