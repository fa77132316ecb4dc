"""k1/kp calibration (section 5.2.3): pure pieces, and recovering a known k1 from a profile the simulator made."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.yade_runner import run_script
from compaction import calibrate, calibration


def test_scaled_rmse_ignores_offset_and_scale_of_porosity():
    p = np.geomspace(1e5, 1e8, 50)
    eps = 0.6 - 0.1 * np.log10(p / 1e5)
    same_shape = (p, 0.3 + 0.5 * (eps - eps.min()))
    assert calibration.scaled_loading_rmse((p, eps), same_shape) == pytest.approx(0.0, abs=1e-12)
    other = (p, 0.6 - 0.3 * np.sqrt(np.log10(p / 1e5)))
    assert calibration.scaled_loading_rmse((p, eps), other) > 0.02


def test_loading_branch_stops_at_the_peak():
    df = pd.DataFrame({"pressure_Pa": [0, 1e6, 5e6, 1e7, 5e6, 0], "porosity": [0.6, 0.5, 0.4, 0.3, 0.31, 0.32], "time_s": np.arange(6.0)})
    x, e = calibration.loading_branch(df)
    assert list(x) == [1e6, 5e6, 1e7] and list(e) == [0.5, 0.4, 0.3]
    t, _ = calibration.loading_branch(df, "time")
    assert t[0] == 0 and t[-1] == 1


def test_best_k1_refines_a_parabola_in_log_k1():
    k = np.array([1000.0, 3000.0, 9000.0])
    r = (np.log(k) - np.log(4000.0)) ** 2 + 0.01
    k_opt, k_grid = calibration.best_k1(k, r)
    assert k_grid == 3000.0 and k_opt == pytest.approx(4000.0, rel=1e-9)
    assert calibration.best_k1([1.0, 2.0], [0.2, 0.1]) == (2.0, 2.0)


def test_kp_for_porosity_interpolates_and_refuses_extrapolation():
    assert calibration.kp_for_porosity([1e5, 2e5], [0.10, 0.14], 0.12) == pytest.approx(1.5e5)
    with pytest.raises(ValueError, match="outside the range"):
        calibration.kp_for_porosity([1e5, 2e5], [0.10, 0.14], 0.2)


TINY = {"formulation": "PH101_e15", "n_particles": {"PH101": 200}, "die_radius": 0.25e-3, "seed": 5, "voxel_box_shrink_d50": 0.5, "curve_voxel_resolution": 0}


@pytest.mark.yade
def test_recovers_a_known_k1_through_yade_batch(tmp_path):
    truth = run_script("compact.py", dict(TINY, k1=4000.0, out=str(tmp_path / "truth")), tmp_path / "truth.job")
    assert truth.returncode == 0, truth.stdout_path.read_text()[-2000:]
    curve = pd.read_csv(tmp_path / "truth" / "compaction.csv")
    profile = tmp_path / "profile.csv"
    curve[curve.phase.isin(["approach", "load"])].rename(columns={"pressure_reported_Pa": "pressure_Pa", "porosity_cylinder": "porosity"})[["time_s", "pressure_Pa", "porosity"]].to_csv(profile, index=False)
    res = calibrate.calibrate(calibrate.parse(["--profile", str(profile), "--k1", "1500,4000,10000", "--particles", "200", "--die-radius", "0.25e-3", "--seed", "5", "--out", str(tmp_path / "cal")]))
    assert res["k1_best_grid_N_m"] == 4000.0
    rm = {row["k1_N_m"]: row["rmse_scaled"] for row in res["k1_grid"]}
    assert rm[4000.0] == pytest.approx(0.0, abs=1e-9) and rm[1500.0] > 0 and rm[10000.0] > 0
    assert 1500.0 < res["k1_N_m"] < 10000.0
    saved = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert saved["k1_best_grid_N_m"] == 4000.0
    assert (tmp_path / "cal" / "calibration.png").stat().st_size > 0
    assert Path(tmp_path / "cal" / "k1" / "grid.table").exists()
