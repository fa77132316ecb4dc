"""The disintegration loop (disintegration/driver.py) against a fake engine, without YADE:
front, wetting, swelling, mass rules, stop rule, outputs, checkpoint and resume, failures."""

import math

import numpy as np
import pandas as pd
import pytest

import params
from disintegration.driver import EXIT_DONE, EXIT_INVALID, DisintegrationRun
from measures.curves import swelling_maximum
from params import ParameterError
from runfolder.checkpoint import latest_checkpoint
from runfolder.manifest import load_manifest
from testdata.fake_engine import FakeEngine, Interrupted, fcc_packing, write_compaction_folder


@pytest.fixture(scope="module")
def packing():
    return fcc_packing(radius=40e-6, tablet_radius=250e-6, height=260e-6, minor_every=7)


@pytest.fixture()
def compact(tmp_path, packing):
    return write_compaction_folder(tmp_path / "compact", *packing)


def start(compact, out, engine_kw=None, **raw):
    """The adapter's part, as yade_scripts/disintegrate.py does it: validate, open, load the scene, execute."""
    run = DisintegrationRun(
        dict(dict(state=str(compact), out=str(out), voxel_resolution=50, vtk=False, threads=1), **raw), "test"
    )
    if run.nothing_to_do:
        return run, None
    scene = run.open()
    engine = FakeEngine.load(scene.state_file, **(engine_kw or {}))
    return run, run.execute(engine)


def test_a_run_swells_to_a_confirmed_maximum_and_writes_its_folder(compact, tmp_path, packing):
    out = tmp_path / "run"
    run, code = start(compact, out, stop="max", end_time=200.0, snapshot_interval=5.0)
    assert code == EXIT_DONE
    man = load_manifest(out, required=True)
    res = man["results"]
    ts = pd.read_csv(out / "timeseries.csv")
    # the front: Table 5.6 power law of the formulation, L = a t^b, until it is through
    law = params.load_liquid().power_law["PH101_CCS5"]
    inside = ts["front_depth_m"] < res["h0_m"]
    assert np.allclose(ts.loc[inside, "front_depth_m"], law.a * ts.loc[inside, "time_s"] ** law.b, rtol=1e-9)
    # wetting follows the front; every particle is wet at the end; the swelling rises to a plateau
    assert np.all(np.diff(ts["wetted_fraction"]) >= 0) and ts["wetted_fraction"].iloc[-1] == 1.0
    assert ts["swelling_m"].iloc[0] == 0.0 and ts["swelling_m"].max() > 0
    # the stop rule's maximum is the one definition (measures.curves.swelling_maximum) and it was confirmed
    t_max, s_max = swelling_maximum(ts["time_s"], ts["swelling_m"], man["parameters"]["stop_rel_tol"])
    assert res["t_max_s"] == t_max and res["swelling_max_m"] == s_max
    assert res["stop_reason"] == "swelling maximum passed"
    assert ts["time_s"].iloc[-1] >= max(1.5 * t_max, t_max + res["stop_min_hold_s"])
    # swollen radii follow Eq. 5.4-5.5: the last snapshot's PH101 radii near their maximum, masses x f^3 (Eq. 5.10)
    idx = pd.read_csv(out / "snapshots" / "index.csv")
    snap = dict(np.load(out / idx["file"].iloc[-1]))
    f = snap["radius_m"] / snap["radius0_m"]
    assert np.all(f >= 1.0) and f.max() > 1.05
    rho = 1500.0  # the fake engine's density
    m0 = 4.0 / 3.0 * np.pi * snap["radius0_m"] ** 3 * rho
    assert np.allclose(snap["mass_kg"], m0 * f**3, rtol=1e-9)
    # the DEM masses carry the thesis's 3 / (4 r) scaling on top (mass scaling of the scheme)
    assert np.allclose(snap["dem_mass_kg"], m0 * 3.0 / (4.0 * snap["radius0_m"]) * f**3, rtol=1e-9)
    assert man["kind"] == "disintegration" and man["yade_version"] == "fake-engine 1" and man["dem_steps"] > 0
    assert latest_checkpoint(out) is not None  # kept (keep_checkpoint = 1), so that the run can be extended
    # the profile of the updates: where the wall time went besides the DEM steps
    phases = res["wall_by_phase_s"]
    assert {"read", "swelling", "radii", "measure", "voxels", "snapshot", "timeseries", "checkpoint"} <= set(phases)
    assert all(v >= 0 for v in phases.values()) and phases["voxels"] <= phases["measure"]
    outside_measure = sum(v for k, v in phases.items() if k not in ("cells", "voxels"))
    assert res["dem_wall_s"] + outside_measure <= man["wall_s"]


def test_resume_after_a_kill_gives_the_uninterrupted_run(compact, tmp_path):
    kw = dict(stop="end_time", end_time=6.0, checkpoint_every=3, snapshot_interval=2.0)
    _, code = start(compact, tmp_path / "whole", **kw)
    assert code == EXIT_DONE
    with pytest.raises(Interrupted):
        start(compact, tmp_path / "cut", engine_kw={"interrupt_at_run": 12}, **kw)
    assert latest_checkpoint(tmp_path / "cut") is not None and not (tmp_path / "cut" / "manifest.json").exists()
    _, code = start(compact, tmp_path / "cut", resume=1, **kw)
    assert code == EXIT_DONE
    whole = pd.read_csv(tmp_path / "whole" / "timeseries.csv").drop(columns=["wall_s"])
    cut = pd.read_csv(tmp_path / "cut" / "timeseries.csv").drop(columns=["wall_s"])
    pd.testing.assert_frame_equal(whole, cut, check_exact=False, rtol=1e-12, atol=0)
    assert "resumed from checkpoint" in (tmp_path / "cut" / "log.txt").read_text()
    a, b = load_manifest(tmp_path / "whole")["results"], load_manifest(tmp_path / "cut")["results"]
    assert a["t_max_s"] == b["t_max_s"] and a["updates"] == b["updates"]


def test_a_checkpoint_is_also_written_once_its_wall_time_has_passed(compact, tmp_path):
    """checkpoint_every_s: a run whose updates are slow is checkpointed by wall time too, not only every
    checkpoint_every updates (here never by count); resumed from such a checkpoint it is the uninterrupted run."""
    kw = dict(stop="end_time", end_time=6.0, checkpoint_every=1000)
    import json

    def checkpointed_update(out):
        return json.loads((latest_checkpoint(out) / "driver.json").read_text())["counters"]["update"]

    with pytest.raises(Interrupted):
        start(compact, tmp_path / "by_count", engine_kw={"interrupt_at_run": 12}, checkpoint_every_s=0.0, **kw)
    assert checkpointed_update(tmp_path / "by_count") == 0  # only the start's, by count
    with pytest.raises(Interrupted):
        start(compact, tmp_path / "by_wall", engine_kw={"interrupt_at_run": 12}, checkpoint_every_s=1e-6, **kw)
    assert checkpointed_update(tmp_path / "by_wall") > 0
    _, code = start(compact, tmp_path / "by_wall", resume=1, checkpoint_every_s=1e-6, **kw)
    assert code == EXIT_DONE and "resumed from checkpoint" in (tmp_path / "by_wall" / "log.txt").read_text()
    _, code = start(compact, tmp_path / "whole", **kw)
    whole = pd.read_csv(tmp_path / "whole" / "timeseries.csv").drop(columns=["wall_s"])
    cut = pd.read_csv(tmp_path / "by_wall" / "timeseries.csv").drop(columns=["wall_s"])
    pd.testing.assert_frame_equal(whole, cut, check_exact=False, rtol=1e-12, atol=0)


def test_resume_refuses_changed_physics_and_a_finished_run_is_not_rerun(compact, tmp_path):
    kw = dict(stop="end_time", end_time=6.0, checkpoint_every=2)
    with pytest.raises(Interrupted):
        start(compact, tmp_path / "run", engine_kw={"interrupt_at_run": 6}, **kw)
    with pytest.raises(ParameterError, match="radius_step = 0.02 .*allowed to change on resume"):
        start(compact, tmp_path / "run", resume=1, radius_step=0.02, **kw)
    _, code = start(compact, tmp_path / "run", resume=1, **kw)
    assert code == EXIT_DONE
    run, code = start(compact, tmp_path / "run", resume=1, **kw)
    assert run.nothing_to_do and code is None
    with pytest.raises(ParameterError, match="a finished run is already there"):
        DisintegrationRun(dict(state=str(compact), out=str(tmp_path / "run")), "test")


def test_an_invalid_simulation_stops_with_its_last_good_checkpoint(compact, tmp_path):
    out = tmp_path / "run"
    _, code = start(compact, out, engine_kw={"nan_at_run": 5}, stop="end_time", end_time=20.0, checkpoint_every=1)
    assert code == EXIT_INVALID
    assert "FAILED: NaN in particle positions or radii" in (out / "log.txt").read_text()
    assert latest_checkpoint(out) is not None and not (out / "manifest.json").exists()


def test_equal_masses_give_every_sphere_one_mass_and_the_inertia_of_its_radius(compact, tmp_path):
    out = tmp_path / "run"
    _, code = start(compact, out, relax_mass="equal", stop="end_time", end_time=10.0, snapshot_interval=5.0)
    assert code == EXIT_DONE
    idx = pd.read_csv(out / "snapshots" / "index.csv")
    snap = dict(np.load(out / idx["file"].iloc[-1]))
    m = snap["dem_mass_kg"]
    assert np.all(m == m[0])
    assert np.allclose(snap["dem_inertia_kg_m2"], (0.4 * m[0] * snap["radius_m"] ** 2)[:, None], rtol=1e-12)
    assert math.isclose(load_manifest(out)["results"]["dem_mass_kg_min"], m[0])


class RadiusLog(FakeEngine):
    """A fake engine that records the largest radius after every resize, and the DEM steps between resizes."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.resizes = []  # (DEM steps so far, radii)

    def resize(self, idx, radius, **kw):
        super().resize(idx, radius, **kw)
        self.resizes.append((self.steps, self.rad.copy()))


def test_growth_inside_the_relaxation_goes_to_the_same_radii_in_equal_increments(compact, tmp_path):
    def one(name, **raw):
        run = DisintegrationRun(
            dict(
                state=str(compact),
                out=str(tmp_path / name),
                voxel_resolution=50,
                vtk=False,
                threads=1,
                stop="end_time",
                end_time=0.5,
                snapshot_interval=0.0,
                **raw,
            ),
            "test",
        )
        scene = run.open()
        engine = RadiusLog.load(scene.state_file)
        assert run.execute(engine) == EXIT_DONE
        return engine, pd.read_csv(tmp_path / name / "timeseries.csv")

    jump, ts_jump = one("jump")
    grown, ts_grown = one("grown", growth_steps=100, growth_chunk=25)
    # same updates, same radii after each (the swelling is exact in time; growth only changes the path)
    assert list(ts_grown["time_s"]) == list(ts_jump["time_s"])
    assert np.allclose(grown.rad, jump.rad, rtol=1e-12)
    # 4 resizes per update: three increments 25 DEM steps apart, then the update's radii
    updates = len(ts_grown) - 1
    assert len(grown.resizes) == 4 * len(jump.resizes) == 4 * updates
    groups = [grown.resizes[4 * k : 4 * k + 4] for k in range(updates)]
    assert all([b[0] - a[0] for a, b in zip(g, g[1:])] == [25, 25, 25] for g in groups)
    # within an update the radii go in four equal increments from the last update's to this one's
    swelled = 0
    for prev, g in zip(groups, groups[1:]):
        radii = np.array([prev[-1][1]] + [r for _, r in g])
        inc = np.diff(radii, axis=0)
        assert np.allclose(inc, inc[0], rtol=1e-9, atol=1e-18) and np.all(inc >= 0)
        swelled += bool(np.any(inc[0] > 0))
    assert swelled >= 3
    # the growth's DEM steps count: 75 per update on top of the relaxation
    assert ts_grown["relax_steps"].iloc[1:].min() >= 75 + 20


def test_the_model_front_advances_on_the_pore_cells_of_the_packing(compact, tmp_path):
    out = tmp_path / "run"
    _, code = start(compact, out, liquid_mode="model", stop="end_time", end_time=1.0)
    assert code == EXIT_DONE
    ts = pd.read_csv(out / "timeseries.csv")
    man = load_manifest(out)
    # Darcy / Carman-Kozeny front (Eq. 6.1-6.4): each macro step is driven by P_c = gamma cos(theta) / r_c with
    # the r_c the cells ahead of the front had at the start of the step (the previous row's)
    w = params.load_liquid().water
    assert np.all(ts["n_cells"].iloc[1:] > 0) and np.all(np.isfinite(ts["r_c_m"]))
    pc = w.surface_tension * math.cos(w.contact_angle) / ts["r_c_m"].to_numpy()
    assert np.allclose(ts["capillary_pressure_Pa"].to_numpy()[2:], pc[1:-1], rtol=1e-9)
    assert np.all(np.diff(ts["front_depth_m"]) > 0) and np.all(np.isfinite(ts["eps_wetted"]))
    assert man["parameters"]["z"] == pytest.approx(0.00522)  # Table 6.4, PH101 + 5 % CCS


def test_a_z_from_the_regressions_is_a_warning_in_log_and_manifest_and_says_where_it_is_extrapolated(compact, tmp_path):
    from disintegration.config import z_regression_warnings

    out = tmp_path / "run"
    _, code = start(compact, out, liquid_mode="model", z_source="regression", stop="end_time", end_time=0.2)
    assert code == EXIT_DONE
    man = load_manifest(out)
    assert man["warnings"] and "section 6.3.1 regression" in man["warnings"][0]
    assert all(f"WARNING: {w}" in (out / "log.txt").read_text() for w in man["warnings"])
    calibrated = tmp_path / "calibrated"
    start(compact, calibrated, liquid_mode="model", stop="end_time", end_time=0.2)
    assert load_manifest(calibrated)["warnings"] == []  # Table 6.4's own z: nothing to warn of
    # the regressions were fitted on Table 6.4's tablets: PH101 at 10-22 % porosity, 2-8 % CCS
    assert len(z_regression_warnings("PH101_CCS5", 0.15)) == 1
    assert "extrapolated to porosity 5.0 %" in z_regression_warnings("PH101_e10", 0.05)[1]


@pytest.mark.parametrize("face", ["front", "back"])
def test_a_holder_is_recorded_and_its_signal_is_the_opposite_face_moving_away(compact, tmp_path, face):
    out = tmp_path / f"held_{face}"
    run, code = start(compact, out, end_time=2.0, stop="end_time", holder=face, stop_measure="holder")
    assert code == EXIT_DONE
    res = load_manifest(out, required=True)["results"]
    ts = pd.read_csv(out / "timeseries.csv")
    assert res["holder"] == face and math.isfinite(res["holder_z_m"])
    assert res["holder_signal_max_m"] == pytest.approx(ts["holder_signal_m"].max())
    t_max = swelling_maximum(ts["time_s"], ts["holder_signal_m"].fillna(0.0), 0.01)[0]
    assert res["t_max_holder_s"] == pytest.approx(t_max)
    done = (out / "log.txt").read_text().splitlines()[-1]  # the run's end names each measure's maximum
    assert (
        f"(front face; holder signal: {res['t_max_holder_s']:.3g} s, {res['t_star_max_holder']:.4g}; thickness" in done
    )
    # the fake engine's affine swelling splits the tablet within a second: compare while both faces are attached
    ok = ts[["front_probe_z_m", "back_probe_z_m", "holder_signal_m"]].notna().all(axis=1)
    ts = ts[ok]
    grown = ts["thickness_swelling_m"].max()
    assert len(ts) >= 5 and grown > 1e-7
    # the signal is the free face moving away from the holder (the YADE test checks the held face stays)
    free = "back_probe_z_m" if face == "front" else "front_probe_z_m"
    sign = -1.0 if face == "front" else 1.0
    assert np.allclose(ts["holder_signal_m"], sign * (ts[free] - ts[free].iloc[0]), atol=1e-12)
    assert ts["holder_signal_m"].max() > 0


def test_free_tablet_has_no_holder_signal_and_the_holder_measure_needs_a_holder(compact, tmp_path):
    run, code = start(compact, tmp_path / "free", end_time=2.0)
    assert code == EXIT_DONE and pd.read_csv(tmp_path / "free" / "timeseries.csv")["holder_signal_m"].isna().all()
    with pytest.raises(ParameterError, match="stop_measure.*holder"):
        start(compact, tmp_path / "bad", stop_measure="holder")


def test_vtk_snapshots_carry_what_the_driver_knows_and_a_collection_with_physical_times(compact, tmp_path):
    import xml.etree.ElementTree as ET

    out = tmp_path / "vtk_run"
    run, code = start(compact, out, end_time=1.0, stop="end_time", snapshot_interval=0.5, vtk=True)
    assert code == EXIT_DONE
    idx = pd.read_csv(out / "snapshots" / "index.csv")
    pvd = ET.parse(out / "vtk" / "particles.pvd").getroot()
    steps = pvd.findall("./Collection/DataSet")
    assert [float(d.get("timestep")) for d in steps] == pytest.approx(list(idx["time_s"]))
    last = ET.parse(out / "vtk" / steps[-1].get("file")).getroot()
    snap = dict(np.load(out / idx["file"].iloc[-1]))
    arrays = {a.get("Name"): a for a in last.iter("DataArray")}
    n = int(last.find("./PolyData/Piece").get("NumberOfPoints"))
    assert n == len(snap["radius_m"])

    def values(name):
        return np.array(arrays[name].text.split(), dtype=float)

    np.testing.assert_allclose(values("radius0_m"), snap["radius0_m"])
    np.testing.assert_allclose(values("swelling_ratio"), snap["radius_m"] / snap["radius0_m"])
    np.testing.assert_array_equal(values("wetted"), np.isfinite(snap["swell_start_s"]).astype(float))
    np.testing.assert_array_equal(values("material_index"), snap["material_index"])
    np.testing.assert_allclose(values("position_m").reshape(-1, 3), snap["position_m"])
    names = last.find("./PolyData/FieldData/Array[@Name='material_names']").text.split()
    assert names == list(snap["material_names"])
    assert values("swelling_ratio").max() > 1.0 and 0 < values("wetted").mean() <= 1


class Displaced(FakeEngine):
    """A fake engine that keeps the displacements the predictor asked for."""

    moves: list = []

    def displace(self, u):
        Displaced.moves.append(np.asarray(u, float).copy())
        super().displace(u)


def test_the_linear_predictor_moves_the_spheres_once_before_every_relaxation(compact, tmp_path):
    Displaced.moves = []
    out = tmp_path / "run"
    run = DisintegrationRun(
        dict(
            state=str(compact),
            out=str(out),
            voxel_resolution=50,
            vtk=False,
            threads=1,
            relax_predictor="linear",
            stop="end_time",
            end_time=4.0,
            snapshot_interval=5.0,
        ),
        "test",
    )
    scene = run.open()
    assert run.execute(Displaced.load(scene.state_file)) == EXIT_DONE
    ts = pd.read_csv(out / "timeseries.csv")
    updates = int((ts["update"] > 0).sum())
    assert len(Displaced.moves) == updates > 0  # one solve per quasi-static update
    assert any(np.abs(u).max() > 0 for u in Displaced.moves)  # grown spheres in contact: moved
    assert load_manifest(out)["parameters"]["relax_predictor"] == "linear"


@pytest.mark.parametrize("other", [{"holder": "front"}, {"scheme": "realtime"}])
def test_the_predictor_is_refused_where_its_network_does_not_hold(compact, tmp_path, other):
    with pytest.raises(ParameterError, match="relax_predictor"):
        start(compact, tmp_path / "run", relax_predictor="linear", **other)
