"""python -m analysis.calibrate_z: a measured curve and a compact in, z and the power law out (no YADE)."""

import tomllib

import numpy as np
import pandas as pd
import pytest
from scipy.spatial import cKDTree

import params
from analysis import calibrate_z as cz
from liquid.front import FrontIntegrator
from runfolder.manifest import publish_manifest
from testdata.fake_engine import fcc_packing


@pytest.fixture(scope="module")
def compact(tmp_path_factory):
    """A compaction run folder with the snapshot the command reads (an FCC packing with overlapping spheres)."""
    folder = tmp_path_factory.mktemp("compact")
    pos, rad, _ = fcc_packing(radius=40e-6, tablet_radius=300e-6, height=400e-6)
    pairs = cKDTree(pos).query_pairs(2 * 40e-6, output_type="ndarray")
    np.savez(folder / "snapshot.npz", position_m=pos, radius_m=rad, contact_pair=pairs)
    publish_manifest(
        folder,
        {
            "kind": "compaction",
            "parameters": {"formulation": "PH101_e15"},
            "results": {"porosity_in_cylinder_final": 0.2},
        },
    )
    return folder


def test_the_command_recovers_the_z_of_a_model_curve_on_the_compacts_pore_state(compact, tmp_path, capsys):
    state = cz.compact_pore_state(compact)
    assert state["eps0"] == 0.2 and 0 < state["r_c"] < state["r_p0"] == pytest.approx(40e-6)
    w = params.load_liquid().water.values
    front = FrontIntegrator(
        state["eps0"], state["r_p0"], 0.005, w["surface_tension"], w["contact_angle"], w["viscosity"]
    )
    t = np.linspace(0.05, 4.0, 80)
    depth = front.closed_form(t, state["r_c"], state["eps0"])
    curve = tmp_path / "curve.csv"
    pd.DataFrame({"time_s": np.r_[0.0, t], "depth_um": 1e6 * np.r_[0.0, depth]}).to_csv(curve, index=False)
    assert cz.main([str(curve), "--compact", str(compact)]) == 0
    out = tomllib.loads((tmp_path / "curve.z.toml").read_text())
    assert out["z"]["value"] == pytest.approx(0.005, rel=1e-4)
    assert out["z"]["interval_95"][0] <= out["z"]["value"] <= out["z"]["interval_95"][1]
    assert out["z"]["window_depth_mm"] == 0.25 and out["z"]["formulation"] == "PH101_e15"
    assert 0.4 < out["power_law"]["b"] < 0.6  # a model curve at fixed pores grows as t^0.5
    text = capsys.readouterr().out
    lo, hi = out["z"]["interval_95"]
    assert f"z = {out['z']['value']:.4g} (95 % {lo:.4g} - {hi:.4g})" in text and text.startswith("z = 0.005")
    assert "against the whole curve" in text and "RMSE" in text and "power law: L = " in text


def test_a_folder_that_is_not_a_finished_compaction_is_one_error(tmp_path, capsys):
    curve = tmp_path / "curve.csv"
    curve.write_text("time_s,depth_mm\n0,0\n1,0.1\n2,0.15\n3,0.2\n")
    assert cz.main([str(curve), "--compact", str(tmp_path)]) == 2
    assert "not a finished compaction run" in capsys.readouterr().err
    assert not (tmp_path / "curve.z.toml").exists()


def test_a_formulation_file_takes_z_and_the_power_law_from_the_calibration(compact, tmp_path):
    curve = tmp_path / "curve.csv"
    t = np.linspace(0.5, 30.0, 60)
    pd.DataFrame({"time_s": t, "depth_mm": 0.19 * t**0.73}).to_csv(curve, index=False)
    assert cz.main([str(curve), "--compact", str(compact)]) == 0
    f = tmp_path / "mine.toml"
    f.write_text(
        "[formulation]\ncomponents = { PH101 = 95, SSG = 5 }\n"
        'pressure = { value = 150, unit = "MPa", source = "t" }\nporosity = { value = 15, unit = "%", source = "t" }\n'
        '[liquid]\nz_file = "curve.z.toml"\npower_law_file = "curve.z.toml"\n'
    )
    params.clear_formulation_file()
    ff = params.load_formulation_file(f)
    written = tomllib.loads((tmp_path / "curve.z.toml").read_text())
    assert ff.z["mine"].z == pytest.approx(written["z"]["value"])
    assert ff.power_law["mine"].a == pytest.approx(0.19e-3, rel=1e-4) and ff.power_law["mine"].b == pytest.approx(0.73)
    assert str((tmp_path / "curve.z.toml").resolve()) in ff.files  # a changed calibration invalidates the runs
