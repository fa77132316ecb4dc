"""The calibrated compaction section on a machine without the run folders (campaigns/compaction_validation.py):
what was measured is kept from the committed tables, the settled flag and the box paragraph included."""

import pandas as pd

from campaigns import compaction_validation as cv
from campaigns.plans import Record


def _recorded(tmp_path, rows):
    path = tmp_path / "table.csv"
    pd.DataFrame(rows, columns=cv.COLUMNS + ["settled"]).to_csv(path, index=False)
    return Record(path, ("formulation", "scale"), "dem_steps")


def _row(formulation, scale, **kw):
    base = dict.fromkeys(cv.COLUMNS)
    base.update(formulation=formulation, scale=scale, dem_steps=12000, diff_pp=0.5, git_commit="abc")
    return dict(base, **kw)


def test_a_compaction_whose_folder_is_gone_keeps_its_row_and_its_settled_flag(tmp_path):
    record = _recorded(tmp_path, [_row("PH101_e15", cv.REDUCED_SCALE, settled=True), _row("PH101_e22", 0.33)])
    df = cv.table("calibrated", tmp_path / "no_runs", record)
    got = df.set_index("formulation")
    assert bool(got.at["PH101_e15", "settled"]) is True
    assert pd.isna(got.at["PH101_e22", "settled"])  # a table older than the column: unknown, not False
    assert set(df.formulation) == {"PH101_e15", "PH101_e22"}  # every other planned run: not measured, left out
    assert len(record.used) == 2


def test_the_box_paragraph_reads_the_thesis_sets_recorded_in_tablet_porosity(tmp_path):
    row = _row(
        "PH101_e15",
        1.0,
        dem_params="thesis",
        experimental_porosity_pct=14.6,
        in_cylinder_porosity_pct=12.41,
        diff_pp=-2.19,
        thesis_box_porosity_pct=17.11,
    )
    thesis = cv.table("thesis", tmp_path / "no_runs", _recorded(tmp_path, [row]))
    text = cv._box_agreement_text(thesis)
    assert "17.11 %" in text and "12.41 % inside the tablet (-2.19 points)" in text and "4.70 points" in text
    assert cv._box_agreement_text(thesis.iloc[0:0]) == ""  # nothing recorded: no paragraph, no made-up numbers
