"""Run-folder analysis and key numbers on synthetic runs with known answers (docs/run_format.md)."""

import json

import numpy as np
import pandas as pd
import pytest

from analysis import run_analysis, summary
from runfolder import runs
from runfolder.manifest import load_manifest
from testdata.synthetic_run import write_disintegration_run


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return write_disintegration_run(tmp_path_factory.mktemp("runs") / "ccs5")


@pytest.fixture(scope="module")
def analysed(run):
    return run_analysis.analyse_run(run.path)


def test_synthetic_run_follows_the_contract(run):
    ts = runs.load_timeseries(run.path)
    contract = (
        "update, time_s, front_depth_m, z_front_m, r_c_m, capillary_pressure_Pa, permeability_m2, eps_wetted, "
        "eps_wetted_cells, porosity_voxel_tablet, porosity_voxel_wetted, n_cells, mean_pore_radius_m, "
        "tablet_height_m, tablet_radius_m, front_probe_z_m, back_probe_z_m, swelling_m, swelling_normalised, t_star, "
        "wetted_fraction, released_fraction, released_fraction_PH101, released_fraction_CCS, "
        "largest_fragment_fraction, fragments, "
        "force_mean_N, force_max_N, dem_steps, relax_steps, unbalanced_force, wall_s"
    ).split(", ")
    assert list(ts.columns) == contract
    idx = runs.snapshot_index(run.path)
    assert list(idx.columns[:4]) == ["snapshot", "time_s", "front_depth_m", "file"]
    snap = runs.load_snapshot(idx["path"].iloc[1])
    for key in (
        "time_s",
        "front_depth_m",
        "z_top_m",
        "position_m",
        "radius_m",
        "radius0_m",
        "material_index",
        "material_names",
        "force_N",
        "swell_start_s",
        "f_w",
        "in_largest_fragment",
        "contact_pair",
        "cell_centre_m",
        "cell_radius_m",
        "cell_porosity",
        "cell_volume_m3",
    ):
        assert key in snap, key
    man = runs.load_manifest(run.path)
    assert man["kind"] == "disintegration" and set(man["results"]) >= {
        "eps0",
        "h0_m",
        "t_max_s",
        "t_star_max",
        "swelling_max_m",
        "released_fraction_final",
        "time_to_50pct_released_s",
        "stop_reason",
    }
    assert runs.compaction_folder(run.path) == run.compaction_path
    assert runs.run_kind(run.compaction_path) == "compaction"
    assert "pressure_reported_Pa" in runs.load_compaction(run.compaction_path)


def test_key_numbers_match_the_prescribed_run(run):
    s = summary.run_summary(run.path, released_at_s=(run.times[15], 1e6))
    assert s["eps0"] == 0.15 and s["formulation"] == "PH101_CCS5"
    assert s["t_max_s"] == pytest.approx(run.t_max_s, rel=1e-12)
    assert s["t_star_max"] == pytest.approx(run.t_max_s * run.spec.diffusivity / run.h0**2, rel=1e-9)
    assert s["time_to_50pct_released_s"] == pytest.approx(run.t50_released_s, rel=1e-9)  # linear ramp, exact
    assert s["min_ps_ratio"] == pytest.approx(run.known["min_ps_ratio"], rel=1e-12)  # 1 - 0.25 t_end / t_end
    assert s["min_ps_ratio_time_s"] == pytest.approx(run.snapshot_times[-1])
    rel15 = run.spec.rel_max * (run.times[15] - run.times[10]) / (run.times[40] - run.times[10])
    assert s[f"released_fraction_at_{run.times[15]:g}s"] == pytest.approx(rel15)
    assert s["released_fraction_at_1e+06s"] is None  # past the run
    json.dumps(s)  # flat and serialisable


def test_never_half_released_and_porosity_fallback(tmp_path):
    r = write_disintegration_run(
        tmp_path / "slow",
        rel_max=0.4,
        cells="none",
        n_rows=11,
        snapshot_every=5,
        peak_row=5,
        rel_start_row=2,
        rel_end_row=10,
    )
    man = load_manifest(r.path, required=True)
    del man["results"]["eps0"]
    (r.path / "manifest.json").write_text(json.dumps(man))
    s = summary.run_summary(r.path)
    assert s["time_to_50pct_released_s"] is None
    assert s["eps0"] == pytest.approx(0.15)  # first porosity_voxel_tablet
    assert s["min_ps_ratio"] is None  # no triangulation cells


def test_crossing_time():
    assert summary.crossing_time([0, 1, 2, 3], [0, 0.2, 0.6, 1.0], 0.5) == pytest.approx(1.75)
    assert summary.crossing_time([0, 1], [0.7, 0.9], 0.5) == 0.0
    assert summary.crossing_time([0, 1, 2], [0, np.nan, 0.4], 0.5) is None


def test_key_times_and_psd(run, analysed):
    kt = analysed.key_times.set_index("label")
    assert kt.loc["t0", "time_s"] == 0.0
    nearest = run.snapshot_times[np.argmin(np.abs(run.snapshot_times - run.t_max_s))]
    assert kt.loc["max", "time_s"] == pytest.approx(nearest)  # the snapshot nearest the swelling maximum
    assert kt.loc["half", "time_s"] == pytest.approx(
        run.snapshot_times[np.argmin(np.abs(run.snapshot_times - run.t_max_s / 2))]
    )
    psd = analysed.psd
    assert set(psd["label"]) == {"t0", "half", "max"}
    for _, g in psd.groupby("label"):
        assert g["fraction_number"].sum() == pytest.approx(1.0) and g["fraction_volume"].sum() == pytest.approx(1.0)
    snap0 = runs.load_snapshot(runs.snapshot_index(run.path)["path"].iloc[0])
    n_small = int(np.sum(snap0["cell_radius_m"] < 1e-4))
    assert psd[psd["label"] == "t0"]["count"].sum() == n_small  # the 110-150 um cells are filtered out


def test_ps_ratio_against_depth_is_the_prescribed_one(run, analysed):
    d = analysed.ps_ratio_depth
    assert np.isnan(d["ps_ratio"].iloc[0])
    later = d.iloc[1:]
    assert later["ps_ratio"].to_numpy() == pytest.approx(run.ratio_behind(later["time_s"].to_numpy()), rel=1e-12)
    assert np.all(later["n_matched_behind"] > 0)
    assert d["z_front_m"].to_numpy() == pytest.approx(run.z_front)
    assert d["front_depth_m"].to_numpy() == pytest.approx(
        run.spec.power_law[0] * run.snapshot_times ** run.spec.power_law[1]
    )


def test_ps_ratio_against_height_splits_at_the_front(run, analysed):
    pores = analysed.ps_ratio_height_pores
    assert len(pores) and pores["r0_m"].max() < 30e-6
    for t, g in pores.groupby("time_s"):
        behind = g["z_m"] >= g["z_front_m"]
        assert g.loc[behind, "ratio"].to_numpy() == pytest.approx(run.ratio_behind(t))
        assert g.loc[~behind, "ratio"].to_numpy() == pytest.approx(run.spec.ratio_ahead)


def test_fragments_and_voxel_outputs(run, analysed):
    fr = analysed.fragments.groupby("snapshot").first()
    rel = run.spec.rel_max * np.clip((run.snapshot_times - run.times[10]) / (run.times[40] - run.times[10]), 0, 1)
    got = fr["released_fraction"].to_numpy()
    assert got == pytest.approx(run.known["released_fraction_snapshots"], abs=1e-15)
    assert np.all(got >= np.round(rel * run.n_particles) / run.n_particles)  # at least the prescribed releases
    assert np.all(got - rel <= 3.0 / run.n_particles)  # plus the few particles left without any contact
    sizes = analysed.fragments[analysed.fragments["snapshot"] == 0]["size"]
    assert list(sizes) == [run.n_particles]  # one tablet at t = 0
    cub = analysed.cuboid_porosity
    assert len(cub) == len(run.snapshot_times) and cub["porosity_cuboid"].between(0.05, 0.5).all()
    assert np.isnan(cub["porosity_cuboid_wetted"].iloc[0])  # nothing wetted at t = 0
    prof = analysed.porosity_profile
    assert prof.groupby("snapshot")["porosity"].mean().to_numpy() == pytest.approx(cub["porosity_cuboid"].to_numpy())
    assert set(analysed.maps) == {"t0", "half", "max"}
    shape = analysed.maps["t0"]["z"][0].shape
    out = run.path / "analysis"
    m = pd.read_csv(out / "porosity_map_z_t0.csv")
    assert m.shape == (shape[0], shape[1] + 1) and m.columns[0] == "x_m"
    nx, ny, nz = (
        analysed.maps["t0"]["x"][0].shape[0],
        analysed.maps["t0"]["y"][0].shape[0],
        analysed.maps["t0"]["x"][0].shape[1],
    )
    assert (
        shape == (analysed.maps["t0"]["y"][0].shape[0], nx) == (ny, nx)
        and nz == prof.groupby("snapshot").size().iloc[0]
    )
    for name in (
        "key_times.csv",
        "psd.csv",
        "ps_ratio_depth.csv",
        "ps_ratio_height.csv",
        "fragments.csv",
        "porosity_profile.csv",
        "cuboid_porosity.csv",
    ):
        assert (out / name).exists(), name
