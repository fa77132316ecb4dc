"""python -m tablet: one formulation file end to end, and a ranking of several (tiny tablets)."""

import pandas as pd
import pytest

from tablet.__main__ import main

TINY = """
[run]
end_time = 0.6
[run.compaction]
n_particles = {counts}
die_radius = 0.25e-3
voxel_box_shrink_d50 = 0.5
curve_voxel_resolution = 0
[run.disintegration]
voxel_resolution = 50
"""


def blend(tmp_path, name, comps, counts, liquid='z = { value = 0.005, unit = "1", source = "assumed for the test" }'):
    p = tmp_path / "files" / f"{name}.toml"
    p.parent.mkdir(exist_ok=True)
    p.write_text(
        f'[formulation]\nname = "{name}"\ncomponents = {{ {comps} }}\n'
        'pressure = { value = 150, unit = "MPa", source = "t" }\nporosity = { value = 18, unit = "%", source = "t" }\n'
        f"[liquid]\n{liquid}\n" + TINY.format(counts=counts)
    )
    return p


@pytest.mark.parametrize(
    "extra, match",
    [
        ("[run]\nbogus = 1\n", "run.bogus = 1: unknown run parameter"),
        ("[run]\nrelax_tol = 0.1\n", r"run.relax_tol = 0.1: both the compaction and the disintegration have it"),
        ("[run]\nstate = 'x'\n", r"run.state = 'x': set by python -m tablet"),
        ("[run]\nliquid_mode = 'power_law'\n", "gives no \\[liquid\\] power_law for SSGX"),
        ("[run]\nscale = 2.0\n", "scale = 2.0"),
    ],
)
def test_bad_run_settings_are_one_error_before_anything_runs(tmp_path, capsys, extra, match):
    p = tmp_path / "SSGX.toml"
    p.write_text(
        "[formulation]\ncomponents = { PH101 = 95, SSG = 5 }\n"
        'pressure = { value = 150, unit = "MPa", source = "t" }\nporosity = { value = 15, unit = "%", source = "t" }\n'
        '[liquid]\nz = { value = 0.005, unit = "1", source = "t" }\n' + extra
    )
    assert main(["run", str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert match.replace("\\", "") in err, err
    assert not (tmp_path / "out" / "compact").exists()


def test_a_blend_without_a_z_for_the_model_front_is_refused_before_compaction(tmp_path, capsys):
    p = blend(tmp_path, "NOZ", "PH101 = 95, SSG = 5", "{ PH101 = 100, SSG = 10 }", liquid="")
    assert main(["run", str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "no z regression for NOZ" in err and "not SSG" in err and str(p) in err


@pytest.mark.yade
def test_compare_runs_each_file_and_ranks_them_in_one_report(tmp_path, capsys):
    a = blend(tmp_path, "T_SSG5", "PH101 = 95, SSG = 5", "{ PH101 = 120, SSG = 15 }")
    b = blend(tmp_path, "T_LHPC5", "PH102 = 95, L-HPC = 5", "{ PH102 = 60, L-HPC = 12 }")
    out = tmp_path / "cmp"
    # the two formulations as Dask tasks on a local (loopback) cluster of two workers
    assert main(["compare", str(a), str(b), "--out", str(out), "--backend", "dask", "--jobs", "2"]) == 0
    assert "[dask] scheduler tcp://127.0.0.1:" in capsys.readouterr().out
    table = pd.read_csv(out / "ranking.csv")
    assert list(table["rank"]) == [1, 2] and set(table.formulation) == {"T_SSG5", "T_LHPC5"}
    assert table.t_max_s.notna().all() and (table.d_for_t_star_um2_s > 0).all()
    ssg = table.set_index("formulation").loc["T_SSG5"]
    assert "DEM parameters of SSG not calibrated" in ssg.warnings
    assert (out / "ranking.md").read_text().startswith("| rank | formulation | t_max_s |")
    html = (out / "report.html").read_text()
    assert "Ranking" in html and "T_SSG5" in html and "T_LHPC5" in html
    assert "DEM parameters of L-HPC not calibrated" in table.set_index("formulation").loc["T_LHPC5"].warnings
    capsys.readouterr()
    assert main(["compare", str(a), str(b), "--out", str(out)]) == 0  # everything reused
    assert capsys.readouterr().out.count("finished run reused") == 4


@pytest.mark.yade
def test_a_file_with_a_target_porosity_only_gets_the_pressure_searched(tmp_path, capsys):
    p = tmp_path / "TARGET.toml"
    p.write_text(
        '[formulation]\ncomponents = { PH101 = 100 }\nporosity = { value = 16, unit = "%", source = "target" }\n'
        "[run]\nend_time = 0.3\n" + TINY.split("[run]\nend_time = 0.6\n")[1].format(counts="{ PH101 = 150 }")
    )
    out = tmp_path / "t"
    assert main(["run", str(p), "--out", str(out)]) == 0
    tries = pd.read_csv(out / "pressure_search.csv")
    assert 1 <= len(tries) <= 5 and tries.pressure_MPa.is_unique
    best = tries.loc[(tries.porosity_in_tablet_pct - 16).abs().idxmin()]
    from runfolder.manifest import load_manifest

    dis = load_manifest(out / "disintegrate", required=True)
    assert dis["parameters"]["state"] == best.folder  # the try closest to the target became the tablet
    log = capsys.readouterr().out
    assert "pressure search" in log and "prior: PH101 in compaction.csv" in log


def test_calibrate_z_refuses_a_curve_it_cannot_use_before_compacting(tmp_path, capsys):
    p = blend(tmp_path, "NOZ", "PH101 = 95, SSG = 5", "{ PH101 = 100, SSG = 10 }", liquid="")
    curve = tmp_path / "curve.csv"
    curve.write_text("time,depth\n0,0\n1,0.1\n")
    assert main(["calibrate-z", str(curve), str(p), "--out", str(tmp_path / "out")]) == 2
    assert "curve.csv" in capsys.readouterr().err and not (tmp_path / "out").exists()


@pytest.mark.yade
def test_calibrate_z_compacts_a_file_without_a_front_and_fits_z_to_the_users_curve(tmp_path, capsys):
    import tomllib

    import numpy as np

    p = blend(tmp_path, "NOZ", "PH101 = 95, SSG = 5", "{ PH101 = 100, SSG = 10 }", liquid="")
    curve = tmp_path / "curve.csv"
    t = np.linspace(0.5, 30.0, 40)
    pd.DataFrame({"time_s": t, "depth_mm": 0.19 * t**0.73}).to_csv(curve, index=False)
    out = tmp_path / "out"
    assert main(["calibrate-z", str(curve), str(p), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    fit = tomllib.loads((tmp_path / "curve.z.toml").read_text())
    lo, hi = fit["z"]["interval_95"]
    assert lo <= fit["z"]["value"] <= hi and fit["z"]["value"] > 0
    assert fit["power_law"]["b"] == pytest.approx(0.73, rel=1e-3)  # a noiseless power law is recovered
    assert f"z = {fit['z']['value']:.4g} (95 % {lo:.4g} - {hi:.4g})" in text and "RMSE" in text
    assert str(out / "compact") in text  # the pore state is the file's own compact's
    assert (out / "compact" / "manifest.json").exists()


@pytest.mark.yade
def test_an_interrupted_stage_is_resumed_by_the_same_command(tmp_path, capsys):
    import os
    import signal
    import subprocess
    import sys
    import time

    p = blend(tmp_path, "T_RESUME", "PH101 = 95, CCS = 5", "{ PH101 = 120, CCS = 20 }")
    p.write_text(p.read_text().replace("end_time = 0.6", "end_time = 1.5"))
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "tablet", "run", str(p), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 300
        while not (out / "disintegrate" / "checkpoint").is_dir() and time.time() < deadline:
            time.sleep(0.5)
        assert (out / "disintegrate" / "checkpoint").is_dir(), "no disintegration checkpoint within 300 s"
        os.killpg(proc.pid, signal.SIGTERM)  # Ctrl-C / SIGTERM: the YADE child ends first (interrupt_on_signals)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert not (out / "disintegrate" / "manifest.json").exists()
    capsys.readouterr()
    assert main(["run", str(p), "--out", str(out)]) == 0
    log = capsys.readouterr().out
    assert "compact: finished run reused" in log and "disintegrate: resuming disintegrate.py" in log
    from runfolder.manifest import load_manifest

    assert load_manifest(out / "disintegrate", required=True)["results"]["stop_reason"] == "end_time reached"
    text = (out / "disintegrate" / "log.txt").read_text()
    assert "starting from the compact" not in text  # it went on from the checkpoint
    ts = pd.read_csv(out / "disintegrate" / "timeseries.csv")
    assert ts.time_s.is_monotonic_increasing and ts["update"].is_unique and ts.time_s.iloc[-1] == pytest.approx(1.5)


def test_the_command_runs_from_the_user_s_own_folder(tmp_path):
    """A formulator runs ``python -m tablet`` where their formulation files are, not in the checkout."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run(
        [sys.executable, "-m", "tablet", "--help"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert "usage: python -m tablet" in out.stdout and "compare" in out.stdout
