"""End-to-end characterisation CLI on synthetic microscope videos (python -m swelling.characterise)."""

import argparse
import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from swelling import characterise, measurement
from testdata.synthetic_video import CCS, SyntheticParticle, write_mp4, write_tiff

PX5 = (3206.29 / 1280, 2404.72 / 960)
PX10 = (1603.14 / 1280, 1202.36 / 960)
ROOT = Path(__file__).resolve().parents[1]

# two CCS-like particles > 250 um (threshold path), 5x, 1.5 fps, analysed every 2nd frame (30 frames, 39 s)
LARGE_A = SyntheticParticle(a0_um=150, b0_um=125, angle_deg=25, fps=1.5, n_frames=60, pixel_um=PX5, seed=1)
LARGE_B = SyntheticParticle(a0_um=160, b0_um=130, angle_deg=60, fps=1.5, n_frames=60, pixel_um=PX5, seed=2)
# one < 250 um (edge path), 10x, 3 fps (30 frames, 9.7 s)
SMALL = SyntheticParticle(a0_um=65, b0_um=50, angle_deg=-35, fps=3.0, n_frames=30, pixel_um=PX10, seed=3)


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    d = tmp_path_factory.mktemp("videos")
    out = {
        "large_a": write_mp4(d / "large_a.mp4", LARGE_A.frames(), LARGE_A.fps),
        "large_b": write_mp4(d / "large_b.mp4", LARGE_B.frames(), LARGE_B.fps),
        "small": write_tiff(d / "small.tif", SMALL.frames()),
        "blank": write_tiff(d / "blank.tif", SyntheticParticle(contrast=0.0, n_frames=3).frames()),
    }
    (d / "garbage.mp4").write_bytes(b"\x00\x01 definitely not a video " * 40)
    out["garbage"] = d / "garbage.mp4"
    return out


def run_cli(*argv):
    return characterise.main([str(a) for a in argv])


@pytest.fixture(scope="module")
def large_run(videos, tmp_path_factory):
    out = tmp_path_factory.mktemp("large_out")
    rc = run_cli(videos["large_a"], videos["large_b"], "--magnification", 5, "--frame-step", 2,
                 "--material", "CCS", "--density", CCS["rho_s"], "--out", out)  # fmt: skip
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def small_run(videos, tmp_path_factory):
    out = tmp_path_factory.mktemp("small_out")
    rc = run_cli(videos["small"], "--fps", SMALL.fps, "--magnification", 10, "--density", CCS["rho_s"],
                 "--material", "CCS", "--name", "CCS_small", "--overlay-frames", "0,20,last", "--out", out)  # fmt: skip
    assert rc == 0
    return out


def assert_recovered(fit, rel=0.05):
    assert fit["D"] == pytest.approx(CCS["D"], rel=rel)
    assert fit["q_max"] == pytest.approx(CCS["q_max"], rel=rel)


def check_axis_ratio(table, particle):
    a, b = particle.semi_axes_um(table["t_s"].to_numpy())
    np.testing.assert_allclose(table["major_axis_um"] / table["minor_axis_um"], a / b, rtol=0.05)


# --------------------------------------------------------------------------- large particles, MP4, replicates


def test_large_mp4_recovers_d_and_q_max(large_run):
    fit = json.loads((large_run / "fit.json").read_text())
    for p in fit["particles"]:
        assert p["method"] == "threshold" and p["n_frames"] == 30 and p["fps"] == pytest.approx(1.5)
        for fitted in (p["minor"], p["major"], p):  # semi-axes follow Eq. 4.4 exactly; r_p nearly
            assert_recovered(fitted)
    for joint in (fit["minor"], fit["major"], fit):
        assert_recovered(joint)
        assert joint["D_ci95"][0] < joint["D"] < joint["D_ci95"][1]
    # the per-axis fits have their own r0: the first-frame semi-axes
    a_p = fit["particles"][0]
    assert a_p["major"]["r0"] == pytest.approx(150e-6, rel=0.01)
    assert a_p["minor"]["r0"] == pytest.approx(125e-6, rel=0.01)


def test_large_mp4_radius_table(large_run):
    table = pd.read_csv(large_run / "radius.csv")
    assert list(table.columns) == ["particle", *measurement.COLUMNS]
    assert sorted(table["particle"].unique()) == ["large_a", "large_b"]
    for name, truth in (("large_a", LARGE_A), ("large_b", LARGE_B)):
        t = table[table["particle"] == name]
        assert t["frame"].tolist() == list(range(0, 60, 2))
        np.testing.assert_allclose(t["t_s"], np.arange(30) * 2 / 1.5)
        assert t["delta_r_um"].iloc[0] == 0.0 and t["delta_r_um"].iloc[-1] > 60.0
        check_axis_ratio(t, truth)
        a, b = truth.semi_axes_um(t["t_s"].to_numpy())
        np.testing.assert_allclose(t["major_axis_um"], 2 * a, atol=2 * PX5[0])
        np.testing.assert_allclose(t["minor_axis_um"], 2 * b, atol=2 * PX5[0])


def test_large_mp4_fit_json_structure(large_run):
    fit = json.loads((large_run / "fit.json").read_text())
    for d in (fit, fit["minor"], fit["major"], fit["particles"][0], fit["particles"][0]["minor"]):
        for key in ("D", "q_max", "D_ci95", "q_max_ci95", "rmse", "r0", "delta_r_max", "n_points", "fitted"):
            assert key in d
        assert len(d["D_ci95"]) == 2 and len(d["q_max_ci95"]) == 2
        assert 0 < d["rmse"] < 1e-6  # [m]: sub-micron on these videos
    assert fit["fitted"] == ["D", "q_max"] and fit["rho_s"] == CCS["rho_s"]
    rep = fit["replicates"]
    assert set(rep) == {"r_p", "minor", "major"}
    for key, r in rep.items():
        assert r["n"] == 2
        values = [p["D"] if key == "r_p" else p[key]["D"] for p in fit["particles"]]
        assert r["D_mean"] == pytest.approx(np.mean(values))
        assert r["D_sd"] == pytest.approx(np.std(values, ddof=1))
        assert r["q_max_sd"] >= 0
    assert {p["particle"] for p in fit["particles"]} == {"large_a", "large_b"}
    assert fit["particles"][0]["pixel_size_um"] == pytest.approx(list(PX5))


def test_large_mp4_material_toml(large_run):
    fit = json.loads((large_run / "fit.json").read_text())
    entry = tomllib.loads((large_run / "material.toml").read_text())["material"]["CCS_fit"]
    rep = fit["replicates"]["r_p"]
    assert entry["diffusivity"]["unit"] == "um^2/s"
    assert entry["diffusivity"]["value"] == pytest.approx(rep["D_mean"] * 1e12)
    assert entry["diffusivity"]["sd"] == pytest.approx(rep["D_sd"] * 1e12)
    assert entry["q_max"]["value"] == pytest.approx(rep["q_max_mean"])
    assert entry["true_density"]["value"] == CCS["rho_s"] and entry["true_density"]["unit"] == "kg/m^3"
    assert 0.9 < entry["s50"]["value"] <= 1.0
    assert "large_a.mp4" in entry["description"] and "large_b.mp4" in entry["description"]
    import params

    m = params.load_materials(large_run / "material.toml")["CCS_fit"]
    assert m.diffusivity == pytest.approx(rep["D_mean"])
    assert m.true_density == pytest.approx(CCS["rho_s"])


def test_large_mp4_plots_and_overlays(large_run):
    names = sorted(os.listdir(large_run))
    for png in ("delta_r.png", "delta_r_axes.png", "overlay_large_a_00000.png", "overlay_large_a_00058.png",
                "overlay_large_b_00000.png", "overlay_large_b_00058.png"):  # fmt: skip
        assert png in names
        assert (large_run / png).read_bytes()[:4] == b"\x89PNG"
    assert not [n for n in names if n.endswith(".tmp")]


# --------------------------------------------------------------------------- small particle, TIFF


def test_small_tiff_edge_path_recovers_d_and_q_max(small_run):
    fit = json.loads((small_run / "fit.json").read_text())
    (p,) = fit["particles"]
    assert p["method"] == "edges" and p["n_frames"] == 30
    for fitted in (p["minor"], p["major"], p, fit):
        assert_recovered(fitted)
    check_axis_ratio(pd.read_csv(small_run / "radius.csv"), SMALL)
    assert "CCS_small" in tomllib.loads((small_run / "material.toml").read_text())["material"]
    overlays = {"overlay_small_00000.png", "overlay_small_00020.png", "overlay_small_00029.png"}
    assert overlays <= set(os.listdir(small_run))


def test_fit_d_only(videos, tmp_path):
    rc = run_cli(videos["small"], "--fps", SMALL.fps, "--pixel-size", 1.2525, "--frame-step", 3,
                 "--fit", "D", "--q-max", CCS["q_max"], "--density", CCS["rho_s"],
                 "--overlay-frames", "none", "--out", tmp_path)  # fmt: skip
    assert rc == 0
    fit = json.loads((tmp_path / "fit.json").read_text())
    assert fit["fitted"] == ["D"] and fit["q_max"] == CCS["q_max"] and fit["q_max_ci95"] is None
    for fitted in (fit, fit["minor"], fit["major"]):
        assert fitted["D"] == pytest.approx(CCS["D"], rel=0.05)
    entry = tomllib.loads((tmp_path / "material.toml").read_text())["material"]["particle_fit"]
    assert entry["q_max"]["source"] == "given (--q-max)"
    assert "2 x mean first-frame r_p" in entry["d50"]["source"]
    assert not [n for n in os.listdir(tmp_path) if n.startswith("overlay")]
    assert fit["particles"][0]["pixel_size_um"] == [1.2525, 1.2525] and fit["particles"][0]["n_frames"] == 10


# --------------------------------------------------------------------------- errors


def test_unreadable_file_exits_2_without_traceback(videos, tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run(
        [sys.executable, "-m", "swelling.characterise", str(videos["garbage"]), "--magnification", "10",
         "--density", "1403", "--out", str(tmp_path / "out")],
        capture_output=True, text=True, env=env, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "garbage.mp4" in proc.stderr and "not a readable video" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()  # nothing written on failure


@pytest.mark.parametrize(
    "case, extra, message",
    [
        ("blank", ["--fps", "1", "--magnification", "5", "--density", "1403"],
         r"blank\.tif: frame 0: no particle found"),
        ("small", ["--magnification", "10", "--density", "1403"], r"small\.tif: a TIFF stack carries no frame rate"),
        ("small", ["--fps", "3", "--magnification", "10", "--material", "NO_SUCH_MATERIAL"], r"give --density"),
        ("small", ["--fps", "3", "--magnification", "10", "--density", "1403", "--fit", "D"], r"--fit D needs Q_max"),
        ("small", ["--fps", "3", "--magnification", "10", "--density", "1403", "--stop-frame", "3"],
         r"small\.tif: fit of r_p: insufficient data"),
        ("missing", ["--fps", "3", "--magnification", "10", "--density", "1403"], r"missing\.tif: no such file"),
    ],
)  # fmt: skip
def test_errors_exit_2_with_clear_message(videos, tmp_path, capsys, case, extra, message):
    path = videos.get(case, tmp_path / "missing.tif")
    rc = run_cli(path, *extra, "--out", tmp_path / "out")
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("swelling.characterise: error: ")
    assert err.count("\n") == 1
    assert re.search(message, err), err


def args_for(**kw):
    base = dict(material=None, density=None, q_max=None, fit="D,q_max")
    return argparse.Namespace(**{**base, **kw})


def test_material_defaults_from_parameter_library():
    import params

    lib = params.load_material("CCS")
    m = characterise.resolve_material(args_for(material="CCS", fit="D"))
    assert m.rho_s == pytest.approx(lib.true_density) and m.q_max == pytest.approx(lib.q_max)
    assert m.d50 == pytest.approx(lib.d50) and "parameter library" in m.rho_s_source
    assert characterise.resolve_material(args_for(material="CCS", density=1500.0)).rho_s == 1500.0


def test_material_without_library_needs_density(monkeypatch):
    monkeypatch.setitem(sys.modules, "params", None)  # import params -> ImportError
    with pytest.raises(characterise.CharacterisationError, match="not importable.*--density"):
        characterise.resolve_material(args_for(material="CCS"))
    m = characterise.resolve_material(args_for(material="CCS", density=1403.0, q_max=3.16, fit="D"))
    assert (m.rho_s, m.q_max, m.d50) == (1403.0, 3.16, None)


@pytest.mark.parametrize("value", ["inf", "nan", "-3", "0", "1e400", "fast"])
def test_a_frame_rate_that_is_not_a_finite_positive_number_is_refused_at_the_flag(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as stop:
        characterise.main(["x.tif", "--fps", value, "--pixel-size", "1", "--density", "1500", "--out", str(tmp_path)])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "argument --fps" in err and ("finite number > 0" in err or "not a number" in err)
    assert list(tmp_path.iterdir()) == []
