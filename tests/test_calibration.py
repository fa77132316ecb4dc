"""k1/kp calibration (section 5.2.3): pure pieces, and recovering a known k1 from a profile the simulator made."""

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from campaigns import calibrate
from compaction import luding_fit as calibration
from launch.process import run_script


def test_scaled_rmse_ignores_offset_and_scale_of_porosity():
    p = np.geomspace(1e5, 1e8, 50)
    eps = 0.6 - 0.1 * np.log10(p / 1e5)
    same_shape = (p, 0.3 + 0.5 * (eps - eps.min()))
    assert calibration.scaled_loading_rmse((p, eps), same_shape) == pytest.approx(0.0, abs=1e-12)
    other = (p, 0.6 - 0.3 * np.sqrt(np.log10(p / 1e5)))
    assert calibration.scaled_loading_rmse((p, eps), other) > 0.02


def test_loading_branch_stops_at_the_peak():
    df = pd.DataFrame(
        {
            "pressure_Pa": [0, 1e6, 5e6, 1e7, 5e6, 0],
            "porosity": [0.6, 0.5, 0.4, 0.3, 0.31, 0.32],
            "time_s": np.arange(6.0),
        }
    )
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


TINY = {
    "formulation": "PH101_e15",
    "n_particles": {"PH101": 200},
    "die_radius": 0.25e-3,
    "seed": 5,
    "voxel_box_shrink_d50": 0.5,
    "curve_voxel_resolution": 0,
}


def run_calibration(profile, tmp_path):
    return calibrate.calibrate(
        calibrate.parse(
            [
                "--profile",
                str(profile),
                "--k1",
                "1500,4000,10000",
                "--particles",
                "200",
                "--die-radius",
                "0.25e-3",
                "--seed",
                "5",
                "--out",
                str(tmp_path / "cal"),
            ]
        )
    )


@pytest.mark.yade
def test_recovers_a_known_k1_through_yade_batch(tmp_path):
    truth = run_script("compact.py", dict(TINY, k1=4000.0, out=str(tmp_path / "truth")), tmp_path / "truth.job")
    assert truth.returncode == 0, truth.stdout_path.read_text()[-2000:]
    curve = pd.read_csv(tmp_path / "truth" / "compaction.csv")
    profile = tmp_path / "profile.csv"
    curve[curve.phase.isin(["approach", "load"])].rename(
        columns={"pressure_reported_Pa": "pressure_Pa", "porosity_cylinder": "porosity"}
    )[["time_s", "pressure_Pa", "porosity"]].to_csv(profile, index=False)
    from launch.netcheck import ListenWatcher

    with ListenWatcher(os.getpid(), 0.2) as watch:  # yade-batch and its jobs, children of this process
        res = run_calibration(profile, tmp_path)
    assert any(9080 <= port < 11000 for _, _, port in watch.seen), watch.seen  # yade-batch's status page ran
    assert watch.exposed() == [], f"calibration listens beyond loopback: {watch.exposed()}"
    assert res["k1_best_grid_N_m"] == 4000.0
    rm = {row["k1_N_m"]: row["rmse_scaled"] for row in res["k1_grid"]}
    assert rm[4000.0] == pytest.approx(0.0, abs=1e-9) and rm[1500.0] > 0 and rm[10000.0] > 0
    assert 1500.0 < res["k1_N_m"] < 10000.0
    saved = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert saved["k1_best_grid_N_m"] == 4000.0
    assert (tmp_path / "cal" / "calibration.png").stat().st_size > 0
    assert Path(tmp_path / "cal" / "k1" / "grid.table").exists()


# ----------------------------------------------------------------------------- porosity fit (all points at once)


def test_parse_space_and_dimensions():
    dims, fixed = calibration.parse_space("k1=8e3:3e4:log, phi_f=0.15:0.999, kp_over_k1=14")
    assert [d.name for d in dims] == ["k1", "phi_f"] and dims[0].log and not dims[1].log
    assert fixed == {"kp_over_k1": 14.0}
    k1 = dims[0]
    assert float(k1.from_unit(0.5)) == pytest.approx(np.sqrt(8e3 * 3e4))  # log scale: the middle is the geometric mean
    assert float(k1.to_unit(k1.from_unit(0.3))) == pytest.approx(0.3)
    assert float(dims[1].from_unit(1.0)) == pytest.approx(0.999)
    for bad in ("k1", "k1=1:2:lin", "k1=2:1", "k1=0:1:log", "kp_over_k1=14", "k1=a:b"):
        with pytest.raises(ValueError):
            calibration.parse_space(bad)


def test_full_factorial_covers_the_unit_box():
    dims, _ = calibration.parse_space("a=0:1,b=1:10:log")
    g = calibration.full_factorial(dims, 3)
    assert g.shape == (9, 2) and set(np.round(g[:, 0], 6)) == {0.0, 0.5, 1.0}
    assert {tuple(r) for r in g} == {(x, y) for x in (0.0, 0.5, 1.0) for y in (0.0, 0.5, 1.0)}
    with pytest.raises(ValueError):
        calibration.full_factorial(dims, 1)


def test_response_surface_is_exact_for_a_quadratic_and_linear_when_data_are_few():
    rng = np.random.default_rng(0)
    u = rng.random((12, 2))
    truth = lambda x: 0.2 + 0.1 * x[:, 0] - 0.05 * x[:, 1] + 0.03 * x[:, 0] * x[:, 1] + 0.02 * x[:, 1] ** 2  # noqa: E731
    s = calibration.ResponseSurface.fit(u, truth(u), ridge=0.0)
    assert s.quadratic
    test = rng.random((5, 2))
    assert s(test) == pytest.approx(truth(test), abs=1e-12)
    lin = calibration.ResponseSurface.fit(
        u[:4], 0.3 + 0.1 * u[:4, 0], ridge=0.0
    )  # 4 samples: too few for 6 quadratic terms + 1
    assert not lin.quadratic and lin(np.array([[0.5, 0.2]]))[0] == pytest.approx(0.35)
    with pytest.raises(ValueError, match="cannot fit"):
        calibration.ResponseSurface.fit(u[:2], [0.1, np.nan])


def test_porosity_misfit_sums_all_points():
    m = calibration.porosity_misfit([0.10, 0.15, 0.20], [0.095, 0.146, 0.22])
    assert m["diff_pp"] == pytest.approx([0.5, 0.4, -2.0])
    assert m["sse_pp2"] == pytest.approx(0.25 + 0.16 + 4.0) and m["max_abs_pp"] == pytest.approx(2.0)
    assert m["rms_pp"] == pytest.approx(np.sqrt((0.25 + 0.16 + 4.0) / 3))
    off = calibration.porosity_misfit([0.10, 0.15, 0.20], [0.095, 0.146, 0.22], offset=[-0.005, -0.004, 0.02])
    assert off["sse_pp2"] == pytest.approx(0.0, abs=1e-20)


def _model(u):
    """A smooth synthetic 'simulator': three points' porosity against two scaled freedoms."""
    u = np.atleast_2d(u)
    return np.column_stack(
        [
            0.30 - 0.12 * u[:, 0] - 0.05 * u[:, 1] + 0.04 * u[:, 0] ** 2,
            0.22 - 0.08 * u[:, 0] - 0.09 * u[:, 1],
            0.15 - 0.02 * u[:, 0] - 0.10 * u[:, 1] + 0.03 * u[:, 1] ** 2,
        ]
    )


def test_grid_and_refinement_recover_known_parameters_of_a_synthetic_simulator():
    """The search (grid, quadratic surfaces, proposals) finds the parameters that made the targets."""
    truth = np.array([0.37, 0.64])
    target = _model(truth)[0]
    dims, _ = calibration.parse_space("a=0:1,b=0:1")
    u = calibration.full_factorial(dims, 3)
    for it in range(8):
        eps = _model(u)
        surfaces = [calibration.ResponseSurface.fit(u, eps[:, i]) for i in range(3)]
        nxt, pred = calibration.propose(surfaces, target, u, seed=it)
        if nxt is None:
            break
        u = np.vstack([u, nxt])
    best = u[np.argmin([calibration.porosity_misfit(e, target)["sse_pp2"] for e in _model(u)])]
    assert best == pytest.approx(truth, abs=0.02)
    # with an offset (reference minus search scale) the search aims at target - offset on the search scale
    offset = np.array([0.01, -0.005, 0.008])
    nxt, _ = calibration.propose(surfaces, target + offset, u[:9], offset=offset, seed=1)
    assert nxt == pytest.approx(truth, abs=0.02)


def test_calibration_targets_and_freedoms(tmp_path):
    from campaigns import calibrate_porosity as cp

    t = cp.load_targets("table5.8")
    assert list(t.formulation) == ["PH101_e10", "PH101_e15", "PH101_e22", "PH101_CCS2", "PH101_CCS5", "PH101_CCS8"]
    assert t.set_index("formulation").loc["PH101_e10", "pressure_Pa"] == pytest.approx(387e6)
    assert t.set_index("formulation").loc["PH101_e10", "porosity"] == pytest.approx(0.095)
    csv = tmp_path / "t.csv"
    csv.write_text("formulation,pressure_MPa,porosity_pct\nPH101_e15,170,14.6\n")
    assert cp.load_targets(str(csv)).iloc[0].tolist() == ["PH101_e15", 170e6, pytest.approx(0.146)]
    csv.write_text("formulation,pressure_MPa,porosity_pct\nPH999,170,14.6\n")
    with pytest.raises(SystemExit, match="formulation 'PH999' unknown"):
        cp.load_targets(str(csv))
    csv.write_text("formulation,pressure_MPa,porosity_pct\nPH101_e15,170,140\n")
    with pytest.raises(SystemExit, match="porosity must be numbers in"):
        cp.load_targets(str(csv))
    assert cp.compaction_parameters({"k1": 2e4, "kp_over_k1": 10.0, "phi_f": 0.3}) == {
        "k1": 2e4,
        "kp": 2e5,
        "phi_f": 0.3,
    }
    assert cp.compaction_parameters({"kp_over_k1": 14.0}) == {"kp": 1.4e5}  # the thesis's k1 stays
    with pytest.raises(ValueError, match="unknown freedom"):
        cp.compaction_parameters({"mu": 0.3})
    assert cp.set_id({"k1": 1e4, "phi_f": 0.5}) != cp.set_id({"k1": 1e4, "phi_f": 0.5000001})
    with pytest.raises(SystemExit):
        cp.parse(["--levels", "1"])
    with pytest.raises(SystemExit):
        cp.parse(["--space", "k1=3:1"])


@pytest.mark.yade
def test_porosity_calibration_recovers_a_known_k1_on_tiny_tablets(tmp_path):
    """Targets made by the simulator at k1 = 1.3e4 N/m (off the 3-level grid 8e3, 1.2e4, 1.8e4):
    the search finds it back.

    200-sphere PH101 tablets at two Table 5.3 pressures, the same seed as the targets.  The
    tolerance, 15 % in k1, is what the porosity of a 200-sphere tablet resolves: at these pressures
    its porosity moves by about 2 points per factor 2 in k1 and scatters by a few tenths of a point
    between neighbouring parameter values (the packing rearranges).

    The compaction numerics are pinned to the ones of issue 17 (``dt_safety`` 0.3, load inertial
    number 0.008): with issue 19's faster defaults (0.45, 0.012) the same search found k1 within the
    15 % but left 1.1 points of rms misfit at it (measured once, 2026-12-17): on 200 spheres the faster
    pressing scatters the porosity more between neighbouring k1 values.  The test is about the
    search; the scatter is a property of the tiny tablet's numerics, reported in docs/decisions.md.
    """
    from campaigns import calibrate_porosity as cp

    base = (
        '{"n_particles": {"PH101": 200}, "die_radius": 2.5e-4, "voxel_box_shrink_d50": 0.5, '
        '"dt_safety": 0.3, "load_inertial_number": 0.008, "max_inertial_number": 0.01}'
    )
    targets = tmp_path / "targets.csv"
    targets.write_text("formulation,pressure_MPa,porosity_pct\nPH101_e15,170,15\nPH101_e22,105,22\n")
    truth = cp.Calibration(
        cp.parse(
            [
                "--targets",
                str(targets),
                "--space",
                "k1=1e4:2e4:log",
                "--base",
                base,
                "--seed",
                "3",
                "--out",
                str(tmp_path / "truth"),
            ]
        )
    )
    truth.evaluate([{"k1": 1.3e4}], 0.1, "truth")
    made = pd.DataFrame(truth.rows)
    assert made.settled.all(), made
    made[["formulation", "pressure_MPa"]].assign(porosity_pct=made.in_cylinder_porosity_pct).to_csv(
        targets, index=False
    )
    out = tmp_path / "cal"
    argv = [
        "--targets",
        str(targets),
        "--space",
        "k1=8e3:1.8e4:log",
        "--levels",
        "3",
        "--iterations",
        "4",
        "--base",
        base,
        "--seed",
        "3",
        "--out",
        str(out),
    ]
    res = cp.run(cp.parse(argv))
    assert res["best"]["values"]["k1"] == pytest.approx(1.3e4, rel=0.15)
    assert res["best"]["rms_pp"] < 0.5
    ev = pd.read_csv(out / "evaluations.csv")
    assert set(ev.stage) >= {"grid", "refine1"} and ev[ev.set_id == res["best"]["set_id"]].settled.all()
    # a set whose tablets did not settle (the stiff end of the grid springs apart) is reported and left out of the fit
    assert set(ev.set_id[~ev.settled.astype(bool)]) == set(res["unsettled_sets"])
    assert (out / "surface.png").stat().st_size > 0 and "[luding_calibrated.PH101]" in (
        out / "luding_calibrated.toml"
    ).read_text()
    log = (out / "log.txt").read_text()
    assert "ETA" in log and "%" in log
    # resumable: a second run with the same arguments simulates nothing new (every folder is reused)
    n_runs = len(list((out / "runs").glob("*/*/*/manifest.json")))
    res2 = cp.run(cp.parse(argv))
    assert res2["best"] == res["best"] and len(list((out / "runs").glob("*/*/*/manifest.json"))) == n_runs


def test_local_weights_make_a_local_fit():
    """Around its best point a kinked response is fitted locally: the weighted surface follows the near branch."""
    u = np.linspace(0, 1, 9)[:, None]
    y = np.where(u[:, 0] < 0.5, 0.15 - 0.0 * u[:, 0], 0.15 - 0.4 * (u[:, 0] - 0.5))  # flat, then falling
    w = calibration.local_weights(u, [0.875], bandwidth=0.15)
    assert w[-2] == 1.0 and w[0] == pytest.approx(0.02)
    local = calibration.ResponseSurface.fit(u, y, weights=w, ridge=0.0)
    whole = calibration.ResponseSurface.fit(u, y, ridge=0.0)
    truth = 0.15 - 0.4 * 0.3
    err_local, err_whole = abs(local(np.array([[0.8]]))[0] - truth), abs(whole(np.array([[0.8]]))[0] - truth)
    assert err_local < 5e-3 and err_local < err_whole / 2


def test_a_second_calibration_into_a_folder_a_live_one_holds_is_one_error(tmp_path, capsys):
    from types import SimpleNamespace

    from campaigns.calibrate_porosity import run_owned
    from runfolder.lock import owned

    args = SimpleNamespace(out=tmp_path / "cal")
    with owned(args.out, "calibration"):
        assert run_owned(lambda a: "ran", args) == (None, 2)
    assert "calibration" in capsys.readouterr().err
    assert run_owned(lambda a: "ran", args) == ("ran", 0) and not (args.out / ".lock").exists()
