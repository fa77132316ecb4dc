"""docs/validation.md: its sections (one markdown file each in docs/validation/, written by the command
named in it) and their assembly in pipeline order; the markdown table they share."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from runfolder.files import PROJECT_ROOT, write_text

DOCS = PROJECT_ROOT / "docs"
SECTIONS = DOCS / "validation"


class SectionWouldLose(RuntimeError):
    """Regenerating a section here would drop what its committed version holds (its runs' folders are not here);
    raised before anything is written."""


ORDER = ["foundation", "compaction", "compaction_calibrated", "disintegration", "disintegration_calibrated", "schemes"]


def md_table(df: pd.DataFrame, floatfmt: dict | None = None) -> str:
    """A markdown table of ``df``; floats by ``floatfmt[column]`` (default ``.4g``), NaN as an empty cell."""
    floatfmt = floatfmt or {}
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for _, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            if isinstance(v, float):
                cells.append("" if math.isnan(v) else format(v, floatfmt.get(c, ".4g")))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def and_list(names) -> str:
    """Names in prose: ``a``, ``a and b``, ``a, b and c``."""
    names = [str(n) for n in names]
    return " and ".join(names) if len(names) < 3 else ", ".join(names[:-1]) + " and " + names[-1]


def write_section(name: str, markdown: str) -> Path:
    """Write one section and reassemble ``docs/validation.md``."""
    path = write_text(SECTIONS / f"{name}.md", markdown.rstrip() + "\n")
    assemble()
    return path


def assemble() -> Path:
    """Concatenate the sections present into ``docs/validation.md`` (in pipeline order)."""
    parts = [
        "# Validation against the thesis\n\nEvery number below was computed by the command named in its section; "
        "nothing is typed in by hand.\nSections missing here have not been generated yet.\n"
    ]
    names = [n for n in ORDER if (SECTIONS / f"{n}.md").exists()]
    names += sorted(p.stem for p in SECTIONS.glob("*.md") if p.stem not in ORDER)
    for n in names:
        parts.append((SECTIONS / f"{n}.md").read_text())
    return write_text(DOCS / "validation.md", "\n".join(parts))
