"""The pure-Python showcase writes its CSVs, PNGs and manifest."""

import numpy as np
import pandas as pd
import pytest

from campaigns import model_showcase as demo
from runfolder.manifest import load_manifest


def test_demo_outputs(tmp_path):
    res = demo.run(tmp_path)
    for name in (
        "single_particle_swelling.csv",
        "single_particle_summary.csv",
        "liquid_front.csv",
        "liquid_front_summary.csv",
        "single_particle_swelling.png",
        "liquid_front.png",
        "manifest.json",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    sw = pd.read_csv(tmp_path / "single_particle_swelling.csv")
    assert set(sw.material) == {"PH101", "PH102", "MCC500", "MCC700", "MCC1000", "CCS", "SSG", "L-HPC"}
    assert {"t_s", "r_um", "delta_r_um"} <= set(sw.columns)
    for _, g in sw.groupby("material"):
        assert np.all(np.diff(g.delta_r_um.to_numpy()) >= 0)
    summ = res["swelling"].set_index("material")
    assert summ.loc["CCS", "delta_r_max_um"] == pytest.approx(16.0, abs=0.05)
    fr = pd.read_csv(tmp_path / "liquid_front.csv")
    assert {"t_s", "L_power_law_mm", "L_model_rh_mm", "L_model_fit_mm"} <= set(fr.columns)
    # faster penetration in more porous tablets, for the power laws and the model alike
    l10 = res["fronts"].set_index("formulation")
    assert (
        l10.loc["PH101_e10", "L10_power_law_mm"]
        < l10.loc["PH101_e15", "L10_power_law_mm"]
        < l10.loc["PH101_e22", "L10_power_law_mm"]
    )
    assert (
        l10.loc["PH101_e10", "L10_model_rh_mm"]
        < l10.loc["PH101_e15", "L10_model_rh_mm"]
        < l10.loc["PH101_e22", "L10_model_rh_mm"]
    )
    man = load_manifest(tmp_path, required=True)
    assert man["kind"] == "demo" and "git_commit" in man and man["versions"]["numpy"].startswith("1.")
    with open(tmp_path / "liquid_front.png", "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
