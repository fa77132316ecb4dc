"""A tiny compact (150 spheres) swollen by yade_scripts/disintegrate.py: front, wetting, scaling, contacts,
schemes, resume."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import params
from launch.process import LOOPBACK, YADE_PYTHON, run_script, write_table
from runfolder.manifest import load_manifest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.yade


@pytest.fixture(scope="module")
def compact(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("compact")
    out = tmp / "run"
    p = dict(
        formulation="PH101_e22",
        n_particles={"PH101": 150},
        die_radius=0.22e-3,
        out=str(out),
        voxel_box_shrink_d50=0.5,
        curve_voxel_resolution=0,
        seed=5,
    )
    res = run_script("compact.py", p, tmp)
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    return out


def resumed_at(log_path):
    """The update a resumed or extended run continued from (its log's ``resumed from ... (update N, ...)`` line)."""
    import re

    m = re.search(r"resumed from \S+ at t = \S+ s \(update (\d+),", log_path.read_text())
    assert m, "no 'resumed from' line in the log"
    return int(m.group(1))


def run_yade_script(script, cwd):
    """``yade -n -x script`` through the loopback wrapper (its servers on 127.0.0.1)."""
    return subprocess.run(
        [YADE_PYTHON, str(LOOPBACK), "yade", "-n", "-x", str(script)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def disintegrate(compact, tmp, **extra):
    p = dict(dict(state=str(compact), out=str(tmp / "run"), stop="end_time", voxel_resolution=50, vtk=False), **extra)
    res = run_script("disintegrate.py", p, tmp)
    return res, tmp / "run"


@pytest.fixture(scope="module")
def quasistatic(compact, tmp_path_factory):
    res, out = disintegrate(compact, tmp_path_factory.mktemp("qs"), end_time=0.4, snapshot_interval=0.2)
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    return out


def snapshots(run):
    idx = pd.read_csv(run / "snapshots" / "index.csv")
    return [dict(np.load(run / f)) for f in idx["file"]]


def test_power_law_front_advances_as_a_t_to_the_b(quasistatic):
    ts = pd.read_csv(quasistatic / "timeseries.csv")
    law = params.load_liquid().power_law["PH101_e22"]
    assert len(ts) >= 3
    np.testing.assert_allclose(ts["front_depth_m"], law.a * ts["time_s"] ** law.b, rtol=1e-12, atol=0)
    assert ts["time_s"].iloc[-1] == pytest.approx(0.4)
    assert ts["time_s"].is_monotonic_increasing and ts["update"].is_unique


def test_wetted_particles_swell_and_dry_ones_do_not(quasistatic):
    last = snapshots(quasistatic)[-1]
    wet = np.isfinite(last["swell_start_s"])
    assert 0 < wet.sum() < wet.size  # the front is inside the tablet at t = 0.4 s
    assert np.all(last["radius_m"][wet] > last["radius0_m"][wet])
    np.testing.assert_array_equal(last["radius_m"][~wet], last["radius0_m"][~wet])
    depth = last["z_top_m"] - last["position_m"][:, 2]
    d50 = params.load_dem().psd["PH101"].dem_d50
    # wetted particles had their centre above the front; dry ones below it (up to what relaxation moved them)
    assert np.all(depth[~wet] > last["front_depth_m"] - 0.1 * d50)
    assert np.all(depth[wet] < last["front_depth_m"] + 0.1 * d50)


def test_mass_and_all_inertia_components_scale_with_growth(quasistatic):
    first, last = snapshots(quasistatic)[0], snapshots(quasistatic)[-1]
    f = last["radius_m"] / first["radius_m"]
    for key in ("mass_kg", "dem_mass_kg"):  # physical, and what YADE integrates (default relax_mass = scaled)
        np.testing.assert_allclose(last[key] / first[key], f**3, rtol=1e-9)
    for key in ("inertia_kg_m2", "dem_inertia_kg_m2"):
        np.testing.assert_allclose(last[key] / first[key], (f**5)[:, None] * np.ones(3), rtol=1e-9)


def test_quasistatic_time_step_follows_the_growing_dem_masses(quasistatic):
    """dt = dt_safety sqrt(m_min/kp) of the masses after each radius update (they grow by f^3)."""
    ts = pd.read_csv(quasistatic / "timeseries.csv")
    idx = pd.read_csv(quasistatic / "snapshots" / "index.csv")
    kp = params.load_dem().luding.kp
    for snap, t in zip(snapshots(quasistatic), idx["time_s"]):
        dt = ts.loc[np.isclose(ts["time_s"], t, rtol=0, atol=1e-9), "dem_dt_s"]
        assert len(dt) == 1
        safety = load_manifest(quasistatic, required=True)["parameters"]["dt_safety"]
        assert float(dt.iloc[0]) == pytest.approx(safety * np.sqrt(snap["dem_mass_kg"].min() / kp), rel=1e-9)
    assert ts["dem_dt_s"].is_monotonic_increasing  # masses only grow


def test_model_front_advances_with_the_pore_state_it_measured(compact, tmp_path):
    """Eq. 6.1-6.4 on the packing: L^2 = 2 Pc / (eps0 eta) x the integral of K dt, each row's Pc and K being those
    of the interval that ends at it (from the pore state measured before it); the progress line counts
    to a finite end."""
    res, out = disintegrate(compact, tmp_path, liquid_mode="model", stop="max", end_time=0.3, snapshot_interval=0.0)
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    ts = pd.read_csv(out / "timeseries.csv")
    man = load_manifest(out, required=True)
    eta, eps0 = params.load_liquid().water.viscosity, man["results"]["eps0"]
    assert len(ts) >= 4 and ts["time_s"].iloc[-1] == pytest.approx(0.3)
    steps = ts.iloc[1:]  # row 0 is t = 0, before any interval
    assert np.all(np.isfinite(steps[["r_c_m", "capillary_pressure_Pa", "permeability_m2"]].to_numpy()))
    assert np.all(steps["capillary_pressure_Pa"] > 0) and np.all(steps["permeability_m2"] > 0)
    k_integral = np.cumsum(steps["permeability_m2"].to_numpy() * np.diff(ts["time_s"].to_numpy()))
    expected = 2.0 * steps["capillary_pressure_Pa"].to_numpy() * k_integral / (eps0 * eta)
    np.testing.assert_allclose(steps["front_depth_m"].to_numpy() ** 2, expected, rtol=1e-9)
    assert ts["front_depth_m"].is_monotonic_increasing and ts["front_depth_m"].iloc[0] == 0.0
    log = (out / "log.txt").read_text()
    assert "| 100.0 % | ETA       0 s" in log.splitlines()[-1]


def test_quasistatic_relaxes_with_equal_dem_masses_on_request(compact, tmp_path):
    """relax_mass = equal: one numerical mass for all, inertia of a uniform sphere of it at the current radius."""
    res, out = disintegrate(compact, tmp_path, relax_mass="equal", end_time=0.3, snapshot_interval=0.3)
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    first, last = snapshots(out)[0], snapshots(out)[-1]
    assert np.any(last["radius_m"] > first["radius_m"])
    for snap in (first, last):
        m = snap["dem_mass_kg"]
        np.testing.assert_allclose(m, m[0], rtol=0)
        np.testing.assert_allclose(
            snap["dem_inertia_kg_m2"], (0.4 * m * snap["radius_m"] ** 2)[:, None] * np.ones(3), rtol=1e-12
        )
    assert first["dem_mass_kg"][0] == last["dem_mass_kg"][0]
    # the DEM mass is the smallest of the thesis's 3/(4 r) scaling (the time step is the thesis rule's)
    assert first["dem_mass_kg"][0] == pytest.approx(
        float(np.min(first["mass_kg"] * 3.0 / (4.0 * first["radius0_m"]))), rel=1e-9
    )


def test_growth_inside_the_relaxation_reaches_the_same_radii_and_force_balance(compact, quasistatic, tmp_path):
    """growth_steps > 0: the same updates and radii as the jump (the swelling is exact in time), masses x f^3,
    and every relaxation converged to relax_tol, as the jump's."""
    res, out = disintegrate(compact, tmp_path, end_time=0.4, snapshot_interval=0.2, growth_steps=100, growth_chunk=25)
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    jump, grown = pd.read_csv(quasistatic / "timeseries.csv"), pd.read_csv(out / "timeseries.csv")
    np.testing.assert_array_equal(grown["time_s"], jump["time_s"])
    a, b = snapshots(quasistatic)[-1], snapshots(out)[-1]
    # a particle is wetted when the front passes its centre, at the exact crossing time, and the path moves
    # the centres a little: the same particles are wet (to one or two at the front), wetted at nearly the same times
    wa, wb = np.isfinite(a["swell_start_s"]), np.isfinite(b["swell_start_s"])
    assert wb.sum() > 10 and np.sum(wa != wb) <= 2
    both = wa & wb
    np.testing.assert_allclose(b["swell_start_s"][both], a["swell_start_s"][both], atol=0.01)
    np.testing.assert_allclose(b["radius_m"][both], a["radius_m"][both], rtol=1e-3)
    f = b["radius_m"] / b["radius0_m"]
    np.testing.assert_allclose(b["dem_mass_kg"] / snapshots(out)[0]["dem_mass_kg"], f**3, rtol=1e-9)
    tol = load_manifest(out, required=True)["parameters"]["relax_tol"]
    assert (grown["relax_capped"] == 0).all() and (grown["unbalanced_force"].iloc[1:] < tol).all()
    assert (grown["relax_steps"].iloc[1:] >= 75 + 25).all()  # three increments 25 steps apart, then the relaxation
    # both relaxed to the same criterion; both swell.  How far the two paths' swelling differ is a question of
    # accuracy, measured in make bench-speed-scan: on this 150-sphere tablet it was 3 % on one compact and 9 % on
    # another (its path is chaotic), so no tolerance is asserted here
    assert (jump["unbalanced_force"].iloc[1:] < tol).all()
    for col in ("swelling_m", "thickness_swelling_m"):
        assert grown[col].iloc[-1] > 0 and jump[col].iloc[-1] > 0


def test_outputs_and_manifest(quasistatic):
    man = load_manifest(quasistatic, required=True)
    assert man["kind"] == "disintegration" and man["results"]["stop_reason"] == "end_time reached"
    assert 50 < man["results"]["peak_rss_mb"] < 4000  # a YADE process with 150 spheres: some 100 MB
    ts = pd.read_csv(quasistatic / "timeseries.csv")
    for col in (
        "front_depth_m",
        "swelling_m",
        "t_star",
        "released_fraction",
        "largest_fragment_fraction",
        "fragments",
        "force_mean_N",
        "porosity_voxel_tablet",
        "relax_steps",
    ):
        assert col in ts.columns
    assert ts["swelling_m"].iloc[-1] > 0
    assert (ts["relax_steps"].iloc[1:] > 0).all()
    snap = snapshots(quasistatic)[0]
    assert snap["cell_radius_m"].size > 0 and np.all(snap["cell_radius_m"] >= 0)
    # the finished run keeps its last checkpoint (extend = 1 continues from it)
    from runfolder.checkpoint import latest_checkpoint, read_checkpoint

    kept = latest_checkpoint(quasistatic)
    assert kept is not None
    _, meta, ts_kept = read_checkpoint(kept)
    assert len(ts_kept) == len(ts) and meta["parameters"]["end_time"] == 0.4
    # the two-face thickness: front minus back probe height, relative to t = 0
    gap = ts["front_probe_z_m"] - ts["back_probe_z_m"]
    np.testing.assert_allclose(ts["thickness_swelling_m"], gap - gap.iloc[0], rtol=0, atol=1e-12)
    assert man["results"]["thickness_swelling_max_m"] == pytest.approx(ts["thickness_swelling_m"].max(), rel=1e-12)
    assert man["results"]["stop_measure"] == "front_face"
    # eps0: the thesis's box porosity with the box's corners outside the (0.22 mm radius) tablet removed
    from measures.voxels import box_outside_fraction, porosity_inside_cylinder

    r = man["results"]
    assert man["parameters"]["porosity_box"] == "in_cylinder" and r["eps0"] < r["eps0_box"]
    s0 = snapshots(quasistatic)[0]
    att = s0["in_largest_fragment"].astype(bool)
    p0, r0 = s0["position_m"][att], s0["radius_m"][att]
    lo, hi = (p0 - r0[:, None]).min(axis=0), (p0 + r0[:, None]).max(axis=0)
    sh = man["parameters"]["voxel_box_shrink_d50"] * params.load_dem().psd["PH101"].dem_d50
    axis = 0.5 * (lo[:2] + hi[:2])
    f = box_outside_fraction(
        lo + sh, hi - sh, axis, float(np.max(np.hypot(p0[:, 0] - axis[0], p0[:, 1] - axis[1]) + r0))
    )
    assert f > 0  # 1.7 % here
    assert r["eps0"] == pytest.approx(
        porosity_inside_cylinder(r["eps0_box"], f), rel=1e-4
    )  # the t = 0 snapshot is one DEM step later
    man = load_manifest(quasistatic, required=True)
    assert 0 < man["results"]["dem_wall_s"] < man["wall_s"]
    assert man["results"]["dem_wall_covers_s"] == pytest.approx(man["wall_s"], rel=1e-9)  # counted from the start
    # relaxations ended by the force floor: counted per row and in the manifest; its force scale is
    # the t = 0 mean contact force
    floored = ts["relax_floored"].to_numpy()
    assert np.all(np.diff(floored) >= 0) and floored[0] == 0
    assert man["results"]["relaxations_floored"] == floored[-1]
    log = (quasistatic / "log.txt").read_text()
    assert f"x {man['parameters']['relax_force_floor']:g} x {ts['force_mean_N'].iloc[0]:.3g} N (force floor)" in log


GROW = """
import sys
sys.path.insert(0, {root!r})
from yade import O, utils
from yade.wrapper import *
from yade_scripts.bridge import force_collider_rerun
O.materials.append(LudingMat(k1=1e4, kp=1.4e5, kc=1e3, ks=1e3, PhiF=0.999, G0=0, frictionAngle=0.4, density=1500))
a = O.bodies.append(utils.sphere((0, 0, 0), 1e-4))
b = O.bodies.append(utils.sphere((3.2e-4, 0, 0), 1e-4))
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(aabbEnlargeFactor=1.05)]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=1.05)],
        [Ip2_LudingMat_LudingMat_LudingPhys()], [Law2_ScGeom_LudingPhys_Basic()]),
    NewtonIntegrator(damping=0.5)]
O.dt = 1e-7
O.run(20, True)
for i in (a, b):
    O.bodies[i].shape.radius = 1.7e-4   # now overlapping by 20 um, without moving
if {force}:
    force_collider_rerun((1, 1, 1))
O.run(5, True)
real = O.interactions.has(a, b) and O.interactions[a, b].isReal
print("CONTACT", int(real))
"""


@pytest.mark.parametrize("force", [False, True])
def test_growth_made_contacts_need_a_forced_collider_run(tmp_path, force):
    script = tmp_path / "grow.py"
    script.write_text(GROW.format(root=str(ROOT), force=force))
    proc = run_yade_script(script, tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("CONTACT")][0]
    # YADE's collider misses growth-made contacts unless forced; the driver forces it after every radius update
    assert line == f"CONTACT {int(force)}"


READERS = """
import sys
sys.path.insert(0, {root!r})
import numpy as np
from yade import O
from yade_scripts import bridge
O.load({state!r})
O.engines = O.engines[:3]  # collider and contact law only (no PyRunner of the compaction)
O.run(1, True)
ids = bridge.sphere_ids()
ids = ids[::2]  # a subset: contacts with spheres outside it are left out
index = {{int(b): k for k, b in enumerate(ids)}}
slow = {{}}
for i in O.interactions:  # the plain per-interaction loop
    if i.isReal and i.id1 in index and i.id2 in index:
        slow[(index[i.id1], index[i.id2])] = tuple(i.phys.normalForce)
sph = bridge.Spheres(ids)
pairs, fn = sph.contacts()
fast = dict(zip(map(tuple, pairs.tolist()), map(tuple, fn.tolist())))
pairs2, points, fn2, fs, overlap = bridge.contact_arrays(ids)
pos = np.array([tuple(O.bodies[int(i)].state.pos) for i in ids])
rad = np.array([O.bodies[int(i)].shape.radius for i in ids])
print("N", len(slow), len(fast))
print("SAME_CONTACTS", int(slow.keys() == fast.keys() and all(slow[k] == fast[k] for k in slow)))
print("SAME_FULL", int(np.array_equal(pairs2, pairs) and np.array_equal(fn2, fn)
                       and len(points) == len(overlap) == len(pairs)))
print("SAME_SPHERES", int(np.array_equal(sph.positions(), pos) and np.array_equal(sph.radii(), rad)))
"""


def test_bulk_readers_match_the_per_interaction_loop(compact, tmp_path):
    script = tmp_path / "readers.py"
    script.write_text(READERS.format(root=str(ROOT), state=str(compact / "state.xml")))
    proc = run_yade_script(script, tmp_path)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    out = dict(
        ln.split(" ", 1)
        for ln in proc.stdout.splitlines()
        if ln.split(" ")[0] in ("N", "SAME_CONTACTS", "SAME_FULL", "SAME_SPHERES")
    )
    n_slow, n_fast = map(int, out["N"].split())
    assert n_slow == n_fast > 0
    assert out["SAME_CONTACTS"] == "1" and out["SAME_FULL"] == "1" and out["SAME_SPHERES"] == "1"


def test_realtime_scheme_runs_with_thesis_stepping(compact, tmp_path):
    res, out = disintegrate(compact, tmp_path, scheme="realtime", update_steps=2000, end_time=0.01)
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    ts = pd.read_csv(out / "timeseries.csv")
    np.testing.assert_allclose(np.diff(ts["time_s"]), 2000 * 1e-6, rtol=1e-9)
    man = load_manifest(out, required=True)
    assert man["dem_steps"] == 1 + 5 * 2000 and man["results"]["dt_s"] == pytest.approx(1e-6)
    # the thesis's per-particle density scaling 3/(4 r0) on top of the physical mass, both grown by f^3
    last = snapshots(out)[-1]
    np.testing.assert_allclose(last["dem_mass_kg"], last["mass_kg"] * 3.0 / (4.0 * last["radius0_m"]), rtol=1e-9)


def test_bad_parameters_fail_before_yade_builds_anything(compact, tmp_path):
    res, out = disintegrate(compact, tmp_path, scheme="fast")
    assert res.returncode == 2
    text = res.stdout_path.read_text()
    assert "scheme = 'fast'" in text and "quasistatic" in text
    assert not out.exists()


def test_resume_after_sigkill_gives_the_same_time_series(compact, tmp_path):
    common = dict(end_time=0.6, dt_max=0.05, checkpoint_every=2, snapshot_interval=0.0)
    ref_res, ref = disintegrate(compact, tmp_path / "ref", **common)
    assert ref_res.returncode == 0, ref_res.stdout_path.read_text()[-2000:]
    # the same run, killed mid-way
    work = tmp_path / "killed"
    work.mkdir()
    p = dict(state=str(compact), out=str(work / "run"), stop="end_time", voxel_resolution=50, vtk=False, **common)
    table = write_table(work / "params.table", p)
    env = {**os.environ, "YADE_BATCH": f"{table}:2", "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [
            YADE_PYTHON,
            str(ROOT / "launch" / "loopback.py"),
            "yade",
            "-n",
            "-x",
            str(ROOT / "yade_scripts" / "disintegrate.py"),
        ],
        cwd=work,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    ts_path = work / "run" / "timeseries.csv"
    for _ in range(1500):  # poll for up to ~5 min
        if ts_path.exists() and len(pd.read_csv(ts_path)) >= 6:
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (work / "run" / "manifest.json").exists(), "the run finished before it was killed; make it longer"
    p["resume"] = 1
    res = run_script("disintegrate.py", p, work)
    assert res.returncode == 0, res.stdout_path.read_text()[-2000:]
    a, b = pd.read_csv(ref / "timeseries.csv"), pd.read_csv(work / "run" / "timeseries.csv")
    assert list(b["update"]) == list(range(len(b)))  # no duplicated or missing rows
    assert len(a) == len(b)
    # the rows up to the update it resumed from were written before the kill and read back from the checkpoint:
    # identical, bit for bit, to the uninterrupted run's (both single-threaded from the same compact)
    resumed = resumed_at(work / "run" / "log.txt")
    assert 2 <= resumed < len(b) - 1
    cols = ["update", "time_s", "front_depth_m", "swelling_m", "thickness_swelling_m", "dem_steps"]
    pd.testing.assert_frame_equal(a.iloc[: resumed + 1][cols], b.iloc[: resumed + 1][cols])
    # after the restart YADE rebuilds its interaction list in another order, so forces differ in the last bits and
    # the adaptive macro steps (which depend on positions) by a few parts per million (4.5e-6 measured)
    np.testing.assert_allclose(b["time_s"], a["time_s"], rtol=2e-5)
    law = params.load_liquid().power_law["PH101_e22"]
    np.testing.assert_allclose(b["front_depth_m"], law.a * b["time_s"] ** law.b, rtol=1e-9)
    np.testing.assert_allclose(b["swelling_m"], a["swelling_m"], rtol=0.02, atol=2e-8)
    # the time step follows the current masses (here it grows by 0.2 %), so the resumed process steps
    # as the uninterrupted one
    np.testing.assert_allclose(b["dem_dt_s"], a["dem_dt_s"], rtol=1e-4)  # as the times: radii differ by ppm
    assert "resumed from" in (work / "run" / "log.txt").read_text()
    man = load_manifest(work / "run", required=True)
    assert man["results"]["dem_wall_covers_s"] == pytest.approx(
        man["wall_s"], rel=1e-9
    )  # DEM time counted in both segments


def test_extend_continues_a_finished_run_as_if_it_had_run_on(compact, quasistatic, tmp_path):
    # the same parameters as the quasistatic fixture (0.4 s, a snapshot at 0.2 s), stopped at 0.2 s and extended
    res, run = disintegrate(compact, tmp_path, end_time=0.2, snapshot_interval=0.2)
    assert res.returncode == 0, res.stdout_path.read_text()[-2000:]
    first = load_manifest(run, required=True)
    # a physics parameter may not change: refused before anything is touched
    res, _ = disintegrate(compact, tmp_path, end_time=0.4, snapshot_interval=0.2, extend=1, radius_step=0.02)
    assert res.returncode == 2
    text = res.stdout_path.read_text()
    assert "radius_step = 0.02 (the run has 0.01)" in text and "end_time" in text
    assert load_manifest(run, required=True) == first
    res, _ = disintegrate(compact, tmp_path, end_time=0.4, snapshot_interval=0.2, extend=1)
    assert res.returncode == 0, res.stdout_path.read_text()[-2000:]
    man = load_manifest(run, required=True)
    assert man["parameters"]["end_time"] == 0.4 and man["results"]["stop_reason"] == "end_time reached"
    assert man["dem_steps"] > first["dem_steps"] and not (run / "manifest.previous.json").exists()
    a, b = pd.read_csv(quasistatic / "timeseries.csv"), pd.read_csv(run / "timeseries.csv")
    assert list(b["update"]) == list(range(len(b))) and len(a) == len(b)
    k = resumed_at(run / "log.txt")
    assert b["time_s"].iloc[k] == pytest.approx(0.2, abs=1e-12) and len(b) > k + 1
    cols = ["update", "time_s", "front_depth_m", "swelling_m", "dem_steps"]
    pd.testing.assert_frame_equal(
        a.iloc[: k + 1][cols], b.iloc[: k + 1][cols]
    )  # the first run's rows, as the 0.4 s run had them
    # as after a resume: the restarted process rebuilds its interactions in another order (last bits of the forces)
    print(
        "extend deviation: time",
        float((b["time_s"] / a["time_s"] - 1).abs().max()),
        "swelling",
        float((b["swelling_m"] - a["swelling_m"]).abs().max()),
    )
    np.testing.assert_allclose(b["time_s"], a["time_s"], rtol=2e-5)
    np.testing.assert_allclose(b["swelling_m"], a["swelling_m"], rtol=0.02, atol=2e-8)
    assert "extending the finished run" in (run / "log.txt").read_text()


def test_a_calibrated_compact_carries_its_luding_set_downstream(tmp_path):
    """dem_params = "calibrated": the compact is built with the calibrated materials, and the disintegration
    takes its stable step from their kp and records the set in its manifest."""
    cal = params.load_dem().luding_calibrated["PH101"]
    p = dict(
        formulation="PH101_e22",
        n_particles={"PH101": 150},
        die_radius=0.22e-3,
        out=str(tmp_path / "compact"),
        voxel_box_shrink_d50=0.5,
        curve_voxel_resolution=0,
        seed=5,
        dem_params="calibrated",
    )
    res = run_script("compact.py", p, tmp_path / "c")
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    comp = load_manifest(tmp_path / "compact", required=True)
    assert (
        comp["parameters"]["luding"]["PH101"]["kp"] == cal.kp
        and comp["parameters"]["luding"]["PH101"]["phi_f"] == cal.phi_f
    )
    res, out = disintegrate(tmp_path / "compact", tmp_path / "d", end_time=0.1, snapshot_interval=0.1)
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    man = load_manifest(out, required=True)
    assert (
        man["compaction"]["dem_params"] == "calibrated" and man["compaction"]["luding"] == comp["parameters"]["luding"]
    )
    r = man["results"]
    assert r["dt_start_s"] == pytest.approx(
        man["parameters"]["dt_safety"] * np.sqrt(r["dem_mass_kg_min"] / cal.kp), rel=1e-12
    )


@pytest.mark.yade
@pytest.mark.parametrize("content", [b"", b"<truncated", b"\x00\x01garbage"])
def test_a_state_yade_cannot_read_is_one_clear_error(tmp_path, content):
    """A compaction folder whose manifest predates checksums and whose state.xml is empty, truncated or garbage:
    exit 2 with one line naming the file, no traceback, no manifest written."""
    comp = tmp_path / "compact"
    comp.mkdir()
    (comp / "manifest.json").write_text(
        json.dumps({"kind": "compaction", "results": {}, "parameters": {"formulation": "PH101_e15"}})
    )
    (comp / "state.xml").write_bytes(content)
    res = run_script("disintegrate.py", {"state": str(comp), "out": str(tmp_path / "dis")}, tmp_path / "job")
    text = res.stdout_path.read_text()
    assert res.returncode == 2, text[-2000:]
    assert "Traceback" not in text and f"{comp / 'state.xml'} cannot be loaded by YADE" in text
    assert not (tmp_path / "dis" / "manifest.json").exists() and not (tmp_path / "dis" / ".lock").exists()


def test_a_front_holder_keeps_the_wetted_face_back_and_the_back_face_carries_the_swelling(
    compact, quasistatic, tmp_path
):
    res, out = disintegrate(compact, tmp_path, end_time=0.4, snapshot_interval=0.2, holder="front")
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    r = load_manifest(out, required=True)["results"]
    free = pd.read_csv(quasistatic / "timeseries.csv")
    held = pd.read_csv(out / "timeseries.csv")
    z_plane = r["holder_z_m"]
    # no sphere crosses the plane by more than an elastic overlap (sphere-wall contacts: springs of kp)
    for snap in snapshots(out):
        top = float((snap["position_m"][:, 2] + snap["radius_m"]).max())
        assert top - z_plane < 0.02 * float(snap["radius0_m"].mean())
    # free, the front face rises; held, it cannot, and the back face moves away from the holder instead
    assert free["swelling_m"].iloc[-1] > 0
    assert held["swelling_m"].iloc[-1] < 0.25 * free["swelling_m"].iloc[-1]
    assert held["holder_signal_m"].iloc[-1] > 0
    np.testing.assert_allclose(
        held["holder_signal_m"], held["back_probe_z_m"].iloc[0] - held["back_probe_z_m"], rtol=0, atol=1e-12
    )


def test_with_wet_bonds_a_tiny_tablet_breaks_into_fragments_whose_masses_add_up_and_bonds_do_not_heal(
    compact, tmp_path
):
    """Issue 22: the wet-bond model on YADE's Luding contacts (disintegration/bonds.py)."""
    res, out = disintegrate(
        compact,
        tmp_path,
        wet_bonds=1,
        wet_bond_factor=0.0,
        wet_bond_time=0.5,
        stop="disintegrated",
        end_time=10.0,
        snapshot_interval=0.5,
    )
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    r = load_manifest(out, required=True)["results"]
    assert r["stop_reason"].startswith("disintegrated") and 0 < r["disintegration_time_s"] < 10.0
    assert r["largest_fragment_mass_fraction_final"] < 0.1
    ts = pd.read_csv(out / "timeseries.csv")
    frags = pd.read_csv(out / "fragments.csv")
    assert len(frags) >= 2
    # every update after t = 0 measures after the removal: the tablet and what was carried away are the whole
    after = ts.iloc[1:]
    np.testing.assert_allclose(after["largest_fragment_mass_fraction"] + after["carried_away_fraction"], 1.0, atol=1e-9)
    last = snapshots(out)[-1]
    dry = last["mass_kg"] / (last["radius_m"] / last["radius0_m"]) ** 3
    away = last["carried_away"]
    assert frags["particles"].sum() == away.sum()
    assert frags["dry_mass_kg"].sum() == pytest.approx(dry[away].sum(), rel=1e-9)
    assert frags["mass_fraction"].sum() == pytest.approx(r["carried_away_fraction_final"], rel=1e-9)
    # the parked spheres touch nothing
    assert not np.isin(np.flatnonzero(away), last["contact_pair"]).any()
    # bonds only weaken, and the compaction's bonds only get fewer
    for snap in snapshots(out):
        assert np.all(snap["bond_kc_N_m"] <= snap["bond_kc0_N_m"] + 1e-12 * snap["bond_kc0_N_m"])
        assert np.all(snap["bond_kc_N_m"][~snap["bond_compaction_pair"]] == 0.0)  # contacts made since never stick
    intact = ts["bonds_intact_fraction"].dropna().to_numpy()
    assert intact[0] > 0.9 and np.all(np.diff(intact) <= 0) and intact[-1] < intact[0]


def test_a_broken_wet_bond_does_not_heal_when_its_spheres_touch_again(compact, tmp_path):
    """With a wet factor above 0, a compaction pair whose contact has no adhesion can only be one that broke
    and touched again (YADE made its physics afresh, from materials without adhesion)."""
    res, out = disintegrate(
        compact, tmp_path, wet_bonds=1, wet_bond_factor=0.3, wet_bond_time=0.5, end_time=3.0, snapshot_interval=0.25
    )
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    healed_again, kept = 0, 0
    for snap in snapshots(out):
        was, kc, kc0 = snap["bond_compaction_pair"], snap["bond_kc_N_m"], snap["bond_kc0_N_m"]
        ratio = kc[was] / kc0[was]
        healed_again += int(np.count_nonzero(ratio == 0.0))  # broken, in contact again, no adhesion
        kept += int(np.count_nonzero(ratio > 0))
        # nothing between: a bond is either intact (at least the wet factor) or broken for good
        assert np.all((ratio == 0.0) | (ratio >= 0.3 - 1e-12))
    assert healed_again > 0 and kept > 0


@pytest.mark.parametrize("predictor", ["linear", "linear_shear"])
def test_the_linear_predictor_reaches_the_same_relaxed_packing_as_plain_relaxation(
    compact, quasistatic, tmp_path, predictor
):
    """relax_predictor (disintegration.predictor) inside YADE: the same convergence test ends every
    relaxation, so the relaxed packing matches the plain relaxation's within the relaxation's own resolution."""
    res, out = disintegrate(compact, tmp_path, end_time=0.4, snapshot_interval=0.2, relax_predictor=predictor)
    assert res.returncode == 0, res.stdout_path.read_text()[-3000:]
    a, b = pd.read_csv(quasistatic / "timeseries.csv"), pd.read_csv(out / "timeseries.csv")
    assert list(a["time_s"]) == list(b["time_s"])
    assert b["relax_capped"].iloc[-1] == 0  # every relaxation met its criterion
    tol = load_manifest(out)["parameters"]["relax_tol"]
    floored = b["relax_floored"].diff().fillna(b["relax_floored"]) > 0
    assert ((b["unbalanced_force"] < tol) | floored).iloc[1:].all()
    # the same swelling and contacts' force scale, within what the tolerance leaves
    end_a, end_b = snapshots(quasistatic)[-1], snapshots(out)[-1]
    # the swelling is the ODE's; a sphere the front reaches a little earlier or later (the packings differ within
    # the tolerance) is a little ahead or behind: 4e-4 of the radius at most here
    np.testing.assert_allclose(end_b["radius_m"], end_a["radius_m"], rtol=2e-3)
    shift = np.linalg.norm(end_b["position_m"] - end_a["position_m"], axis=1)
    assert np.median(shift) < 0.05 * np.median(end_a["radius_m"])
    assert load_manifest(out)["results"]["wall_by_phase_s"]["predictor"] > 0
