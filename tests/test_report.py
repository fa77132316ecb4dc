"""HTML report of synthetic runs: content, offline images checked in headless Chromium, two-run comparison."""

import os
import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from analysis import report
from testdata.synthetic_run import write_disintegration_run

CHROMIUM = shutil.which("chromium")
if CHROMIUM is None and os.environ.get("REQUIRE_ALL") == "1":  # `make test` installed it: missing is a failed install
    raise RuntimeError(
        "chromium is not installed but `make test` requires it (REQUIRE_ALL=1): its system-deps step failed"
    )
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Debian's chromium is not installed (`make test` installs it through system-deps)"
)


def images_loaded(html_path, profile_dir):
    """(loaded, total) images of a page after its load event, read back from headless Chromium's DOM."""
    cmd = [
        CHROMIUM,
        "--headless",
        "--disable-gpu",
        "--no-sandbox",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        f"--user-data-dir={profile_dir}",
        "--virtual-time-budget=5000",
        "--dump-dom",
        html_path.resolve().as_uri(),
    ]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=180).stdout
    body = re.search(r"<body[^>]*>", dom)
    assert body, f"no <body> in Chromium's DOM dump:\n{dom[:500]}"
    total = re.search(r'data-images-total="(\d+)"', body.group(0))
    loaded = re.search(r'data-images-loaded="(\d+)"', body.group(0))
    assert total and loaded, f"the load-time image check did not run: {body.group(0)}"
    return int(loaded.group(1)), int(total.group(1))


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("report_runs")
    a = write_disintegration_run(base / "ccs5")
    b = write_disintegration_run(
        base / "ccs8", seed=2, formulation="PH101_CCS8", power_law=(0.0968e-3, 0.8739), ratio_drop=0.4
    )
    return a, b


@pytest.fixture(scope="module")
def single_report(two_runs):
    return report.build_report([two_runs[0].path])


def test_single_run_report_content(two_runs, single_report):
    run = two_runs[0]
    assert single_report == run.path / "report.html"
    text = single_report.read_text()
    assert "manifest.json" in text and "parameters.formulation" in text and "PH101_CCS5" in text
    for label in ("initial porosity", "T*_max", "time to 50 % released", "minimum PS/PS0"):
        assert label in text
    assert "http://" not in text and "https://" not in text  # nothing fetched from the network
    figs = sorted((run.path / "analysis").glob("fig_*.png"))
    assert len(figs) == 14  # every figure of the run, compaction included
    assert text.count('<img src="data:image/png;base64,') == len(figs)

    # the key numbers in the page are the run's (4 significant digits)
    def shown(quantity):
        return float(
            re.search(rf"<td>{re.escape(quantity)}</td><td>[^<]*</td><td class=\"num\">([^<]+)</td>", text).group(1)
        )

    assert shown("minimum PS/PS0 behind the front (0.2 mm band)") == pytest.approx(run.known["min_ps_ratio"], rel=5e-4)
    assert shown("time to 50 % released") == pytest.approx(run.t50_released_s, rel=5e-4)
    assert shown("initial porosity") == 0.15


@needs_chromium
def test_every_image_loads_in_headless_chromium(single_report, tmp_path):
    loaded, total = images_loaded(single_report, tmp_path / "profile")
    assert total == 14 and loaded == total


@needs_chromium
def test_two_runs_in_one_linked_report_and_a_missing_image_is_detected(two_runs, tmp_path):
    a, b = two_runs
    out = tmp_path / "compare" / "report.html"
    # --no-voxels keeps this test short; the single-run report above draws the voxel figures
    assert report.main([str(a.path), str(b.path), "--out", str(out), "--link-images", "--no-voxels"]) == 0
    text = out.read_text()
    assert "Comparison of 2 runs" in text and 'id="ccs5"' in text and 'id="ccs8"' in text
    assert "data:image" not in text and 'src="../' in text  # relative links from the report's folder
    compare = sorted((tmp_path / "compare" / "analysis").glob("compare_*.png"))
    assert (
        len(compare) == 10
    )  # overlaid: swelling, L, Pc, K, porosity/force, released, PS/PS0, pore size, PSD, compaction
    loaded, total = images_loaded(out, tmp_path / "profile")
    assert total == len(compare) + 2 * 2 and loaded == total  # per run: fragment sizes and Fig. 5.13 (no voxels here)
    # the check is not vacuous: a missing file is counted as not loaded
    compare[0].unlink()
    loaded, total = images_loaded(out, tmp_path / "profile")
    assert loaded == total - 1


def test_compaction_run_alone_and_bad_folders(two_runs, tmp_path):
    out = report.build_report([two_runs[0].compaction_path], out=tmp_path / "c.html")
    text = out.read_text()
    assert "Compaction run" in text and text.count("<img") == 1 and "porosity_voxel_final" in text
    with pytest.raises(FileNotFoundError):
        report.build_report([tmp_path / "missing"])


def test_building_blocks():
    t = report.table_html(pd.DataFrame({"a": [1, 2], "b": [0.5, float("nan")], "c": ["<x>", None]}), caption="cap")
    assert "<caption>cap</caption>" in t and "&lt;x&gt;" in t and t.count("&ndash;") == 2
    m = report.mapping_table_html({"p": {"q": 1, "r": [1, 2]}, "s": "v"})
    assert "p.q" in m and "p.r" in m and "[1, 2]" in m
    html = report.page("T", [report.section_html("S", "<p>x</p>")])
    assert html.startswith("<!DOCTYPE html>") and "data-images-loaded" in html and "<h2>S</h2>" in html


def test_a_folder_that_is_not_a_run_gets_no_report_and_a_damaged_run_a_warning(two_runs, tmp_path, capsys):
    other = tmp_path / "photos"
    other.mkdir()
    (other / "a.txt").write_text("x")
    assert report.main([str(other)]) == 2
    assert "not a run folder" in capsys.readouterr().err and sorted(p.name for p in other.iterdir()) == ["a.txt"]
    run = tmp_path / "cut"
    shutil.copytree(two_runs[0].path, run)
    ts = run / "timeseries.csv"
    ts.write_text("".join(ts.read_text().splitlines(keepends=True)[:-3]))  # rows lost after the run finished
    problem = report.integrity_problem(run, report.runs.load_manifest(run))
    assert problem and "timeseries.csv" in problem
    out = report.build_report([run], out=tmp_path / "cut.html", options=report.AnalysisOptions(voxels=False))
    assert "WARNING: " + problem in out.read_text().replace("&#x27;", "'")
    assert report.integrity_problem(two_runs[0].path, report.runs.load_manifest(two_runs[0].path)) is None


def test_key_numbers_and_figures_come_first_and_the_manifest_is_folded_at_the_end(single_report):
    text = single_report.read_text()
    key, fig = text.index("Key numbers"), text.index("<img")
    folded = text.index("<details><summary>manifest.json (")
    assert key < fig < folded and text.rindex("manifest.json") > fig


def test_profiles_stay_on_the_tablet_when_the_front_has_gone_through(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from analysis import figures

    prof = pd.DataFrame(
        {
            "snapshot": [0, 0, 1, 1],
            "time_s": [0.0, 0.0, 9.0, 9.0],
            "z_front_m": [0.33e-3, 0.33e-3, -3.2e-3, -3.2e-3],  # the second front is 3.5 mm below the top
            "z_m": [0.05e-3, 0.30e-3, 0.05e-3, 0.30e-3],
            "porosity": [0.2, 0.25, 0.3, 0.35],
        }
    )
    captured = {}
    orig = figures._finish

    def keep(fig, out):
        captured["ylim"] = fig.axes[0].get_ylim()
        return orig(fig, out)

    monkeypatch.setattr(figures, "_finish", keep)
    figures.porosity_profiles(prof, tmp_path / "p.png")
    assert captured["ylim"] == pytest.approx((0.05, 0.30))


def test_ps_ratio_panels_keep_the_tablets_heights_when_the_front_has_gone_through(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from analysis import figures

    pores = pd.DataFrame(
        {
            "time_s": [2.0, 2.0, 9.0, 9.0],
            "z_m": [0.05e-3, 0.30e-3, 0.06e-3, 0.31e-3],
            "ratio": [1.0, 0.9, 0.8, 0.7],
            "z_front_m": [0.2e-3, 0.2e-3, -3.2e-3, -3.2e-3],  # the second front 3.5 mm below the top
        }
    )
    captured = {}
    orig = figures._finish

    def keep(fig, out):
        captured["xlim"] = [ax.get_xlim() for ax in fig.axes]
        captured["vlines"] = [len(ax.lines) for ax in fig.axes]
        return orig(fig, out)

    monkeypatch.setattr(figures, "_finish", keep)
    figures.ps_ratio_vs_height(pores, pd.DataFrame(), tmp_path / "ps.png")
    assert captured["xlim"][0] == pytest.approx((0.05, 0.30)) and captured["xlim"][1] == pytest.approx((0.06, 0.31))
    assert captured["vlines"][0] == captured["vlines"][1] + 1  # the front drawn while in the tablet, not after


def test_a_compaction_without_a_recorded_profile_says_its_panels_are_empty(two_runs, tmp_path):
    src = two_runs[0].compaction_path
    run = tmp_path / src.name
    shutil.copytree(src, run)
    table = pd.read_csv(run / "compaction.csv")
    table["pressure_reported_Pa"] = float("nan")
    table.to_csv(run / "compaction.csv", index=False)
    text = report.build_report([run], out=tmp_path / "c.html").read_text()  # (its checksum no longer matches)
    assert "no compression profile was recorded in compaction.csv: the panels below are empty" in text
    full = report.build_report([src], out=tmp_path / "full.html").read_text()
    assert "no compression profile was recorded" not in full


def test_swelling_panels_draw_each_group_normalised_with_its_own_marks(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from analysis import figures

    t = np.linspace(0.0, 1.0, 11)
    a = pd.DataFrame({"t_star": t, "holder_signal_m": 2e-6 * t})
    b = pd.DataFrame({"t_star": t, "holder_signal_m": 5e-6 * np.minimum(t, 0.5)})
    dry = pd.DataFrame({"t_star": t, "holder_signal_m": 0.0 * t})  # never swells: left out
    panels = {"left": {"x": a, "x, thesis scale": b}, "right": {"x": b, "dry": dry}, "third": {"x": a}}
    marks = {"left": {"x": 1.0}, "right": {"x": 0.5}}  # the same label, a mark per panel
    captured = {}
    orig = figures._finish

    def keep(fig, out):
        captured["colours"] = [[ln.get_color() for ln in ax.lines] for ax in fig.axes if ax.get_visible()]
        captured["axes"] = [
            [(ln.get_linestyle(), ln.get_xdata().tolist(), ln.get_ydata().tolist()) for ln in ax.lines]
            for ax in fig.axes
            if ax.get_visible()
        ]
        return orig(fig, out)

    monkeypatch.setattr(figures, "_finish", keep)
    out = figures.swelling_panels(
        panels, tmp_path / "s.png", "holder_signal_m", {"x, thesis scale"}, marks, {"x": "C3"}
    )
    assert out.exists() and len(captured["axes"]) == 3  # the fourth cell of the 2 x 2 grid hidden
    left, right, third = captured["axes"]
    assert [ls for ls, _, _ in left] == ["-", "None", "--"]  # curve, its mark, the dashed thesis-scale curve
    assert left[0][2][-1] == pytest.approx(1.0) and max(left[2][2]) == pytest.approx(1.0)  # each over its max
    assert left[1][1:] == ([1.0], [1.0]) and right[1][1:] == ([0.5], [1.0])  # each panel's own mark
    assert len(right) == 2 and len(third) == 1  # the dry run left out; no mark where none is given
    assert captured["colours"][1][0] == captured["colours"][2][0] == "C3"  # "x" keeps its colour in every panel
