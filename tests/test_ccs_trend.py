"""The disintegrant-trend decomposition's plan and its table (campaigns/ccs_trend.py), without YADE."""

import numpy as np
import pandas as pd
import pytest

from campaigns import ccs_trend as ct
from disintegration.config import DEFAULTS


def test_every_configuration_changes_only_its_own_switches_and_pairs_share_one_compact(tmp_path):
    runs = ct.disintegration_plan(tmp_path)
    comps = ct.compaction_plan(tmp_path)
    base = runs["base_PH101_CCS2"]
    for name, cfg in ct.CONFIGS.items():
        lo, hi = runs[f"{name}_PH101_CCS2"], runs[f"{name}_PH101_CCS8"]
        # the 2 % and 8 % runs of a configuration differ only in their compact, made at one scale, seed, set
        assert {k for k in lo if lo[k] != hi[k]} == {"state", "out"}
        c_lo, c_hi = (comps[p.rsplit("/", 1)[-1]] for p in (lo["state"], hi["state"]))
        assert {k for k in c_lo if c_lo[k] != c_hi[k]} == {"formulation", "out"}
        assert c_lo["scale"] == cfg.get("scale", ct.STUDY_SCALE) and c_lo["seed"] == ct.SEED
        assert c_lo["dem_params"] == cfg.get("dem_params", "thesis")
        small = c_lo["scale"] == ct.SMALL_SCALE  # its own die and box; the thesis's otherwise
        assert ("voxel_box_shrink_d50" in c_lo) == small and ("die_radius" in c_lo) == small
        # against the base: exactly the configuration's disintegration switches
        changed = {k for k in set(lo) | set(base) if lo.get(k) != base.get(k)} - {"state", "out"}
        assert changed == {k for k in cfg if k not in ct.COMPACT_KEYS and cfg[k] != base.get(k)}
        assert all(k in DEFAULTS for k in lo)  # every key is a declared disintegration parameter
    # the base is the code's defaults with the model front, stopped on the thickness (the front-face maximum first)
    assert {k: v for k, v in base.items() if k not in ("state", "out", "resume")} == {
        "liquid_mode": "model",
        "stop_measure": "thickness",
    }
    assert runs["power_law_PH101_CCS2"]["liquid_mode"] == "power_law"  # not the base again


def _series(t_peak, hold_to, n=400):
    t = np.linspace(0.0, hold_to, n)
    s = np.where(t < t_peak, t / t_peak, 1.0 - 0.1 * (t - t_peak) / hold_to)  # rises, then falls slowly
    return pd.DataFrame(
        {"time_s": t, "swelling_m": 1e-4 * s, "front_depth_m": np.minimum(t * 1e-4, 1e-3), "wetted_fraction": 1.0}
    )


@pytest.mark.parametrize("hold_to, confirmed", [(30.0, True), (12.0, False)])
def test_a_measure_is_confirmed_only_when_the_stop_rule_would_have_stopped_inside_the_run(hold_to, confirmed):
    ts = _series(10.0, hold_to)
    par = {"stop_rel_tol": 0.01, "stop_hold": 0.5}
    res = {"h0_m": 1e-3, "stop_min_hold_s": 1.0, "diffusivity_for_t_star_m2_s": 1e-10}
    m = ct.measure_maximum(ts, "front_face", par, res)
    assert m["confirmed"] is confirmed
    assert 9.5 < m["t_max_s"] <= 10.0 and m["t_star_max"] == pytest.approx(m["t_max_s"] * 1e-10 / 1e-6)
    assert m["swelling_max_um"] == pytest.approx(100.0, rel=1e-3)
    assert ct.measure_maximum(ts, "holder", par, res) is None  # a free tablet has no holder signal


def test_the_ratio_is_8_over_2_per_configuration_and_measure():
    rows = [
        dict(
            configuration="base",
            measure="front_face",
            formulation="PH101_CCS2",
            t_star_max=0.01,
            confirmed=True,
            wetted_at_t_max=1.0,
        ),
        dict(
            configuration="base",
            measure="front_face",
            formulation="PH101_CCS8",
            t_star_max=0.02,
            confirmed=False,
            wetted_at_t_max=0.7,
        ),
        dict(
            configuration="power_law",
            measure="front_face",
            formulation="PH101_CCS2",
            t_star_max=0.01,
            confirmed=True,
            wetted_at_t_max=1.0,
        ),
    ]
    r = ct.ratios(pd.DataFrame(rows))
    assert len(r) == 1  # a configuration with one formulation finished has no ratio yet
    assert r.iloc[0].ratio_8_to_2 == 2.0 and not r.iloc[0].both_confirmed
