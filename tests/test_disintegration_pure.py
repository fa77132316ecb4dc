"""Pure pieces of the disintegration driver: configuration, fronts, swelling bookkeeping, macro steps,
checkpoints, pore cells."""

import json
import math

import numpy as np
import pandas as pd
import pytest

import params
from disintegration import (
    ModelFront,
    ParticleSwelling,
    PowerLawFront,
    StopRule,
    choose_interval,
    relaxation_converged,
    validate,
    z_for,
)
from liquid.cells import pore_cells, solid_angles
from liquid.front import FrontIntegrator, PowerLaw
from params import ParameterError
from runfolder.checkpoint import latest_checkpoint, read_checkpoint, write_checkpoint
from swelling.model import radius


@pytest.fixture()
def compact_folder(tmp_path):
    """A fake compaction run folder (manifest + state file) - enough for validation."""
    d = tmp_path / "compact"
    d.mkdir()
    (d / "state.xml").write_text("<yade/>")
    (d / "manifest.json").write_text(
        json.dumps(
            {
                "kind": "compaction",
                "parameters": {"formulation": "PH101_CCS5", "voxel_box_shrink_d50": 2.0},
                "results": {},
            }
        )
    )
    return d


def test_defaults_validate_with_a_compaction_folder(compact_folder):
    cfg = validate({"state": str(compact_folder)})
    assert cfg.scheme == "quasistatic" and cfg.liquid_mode == "power_law" and cfg.formulation == "PH101_CCS5"
    assert cfg.rt_damping == params.load_dem().damping.swelling_power_law
    model = validate({"state": str(compact_folder), "liquid_mode": "model"})
    assert model.z == pytest.approx(0.00522)  # Table 6.4
    assert model.cells_every == 1 and model.rt_damping == params.load_dem().damping.swelling_model


@pytest.mark.parametrize(
    "raw, words",
    [
        ({"scheme": "fast"}, ["scheme = 'fast'", "quasistatic", "realtime"]),
        ({"radius_step": 0.0}, ["radius_step = 0.0", "number in (0, 0.5]"]),
        ({"relax_tol": -1}, ["relax_tol = -1"]),
        ({"end_time": float("nan")}, ["end_time", "finite"]),
        ({"z_source": "given"}, ["z = None", "z_source = 'given'"]),
        ({"cells_every": 3, "liquid_mode": "model"}, ["cells_every = 3"]),
        ({"dt_min": 1.0, "dt_max": 0.1}, ["dt_min = 1.0", "dt_max"]),
        ({"threads": 0}, ["threads = 0"]),
        ({"relax_force_floor": 2.0}, ["relax_force_floor = 2.0", "number in [0, 1]"]),
        ({"stop_measure": "back_face"}, ["stop_measure = 'back_face'", "front_face", "thickness"]),
        ({"extend": 2}, ["extend = 2"]),
        ({"bogus": 1}, ["bogus", "unknown parameter"]),
    ],
)
def test_bad_values_name_key_value_and_range(compact_folder, raw, words):
    with pytest.raises(ParameterError) as err:
        validate({"state": str(compact_folder), **raw}, source="t.table:2")
    msg = str(err.value)
    assert "t.table:2" in msg
    for w in words:
        assert w in msg


def test_voxel_box_thicker_than_a_thin_tablet_is_refused(compact_folder):
    man = json.loads((compact_folder / "manifest.json").read_text())
    man["results"] = {"tablet_height_m": 230e-6}
    (compact_folder / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(ParameterError, match="voxel_box_shrink_d50 = 2.0.*empty"):
        validate({"state": str(compact_folder)})
    assert validate({"state": str(compact_folder), "voxel_box_shrink_d50": 0.5}).voxel_box_shrink_d50 == 0.5


def test_missing_or_wrong_state_folder(tmp_path):
    with pytest.raises(ParameterError, match="no such folder"):
        validate({"state": str(tmp_path / "nope")})
    (tmp_path / "manifest.json").write_text(json.dumps({"kind": "disintegration"}))
    with pytest.raises(ParameterError, match="manifest kind"):
        validate({"state": str(tmp_path)})


def test_z_regression_follows_section_6_3_1():
    assert z_for("PH101_e15", "regression", 0.15) == pytest.approx(1.2293 * 0.15**2.5896)
    # PH101/CCS: exponent method anchored at z_CCS(c) at 15 % (Table 6.5 gives z(15 %) = z_CCS)
    assert z_for("PH101_CCS5", "regression", 0.15) == pytest.approx(0.0097 - 0.0781 * 0.05, rel=1e-12)
    with pytest.raises(ParameterError):
        z_for("PH101_CCS5_missing", "calibrated", 0.15)


def test_power_law_front_interface():
    f = PowerLawFront(PowerLaw.from_mm(0.2395, 0.547))
    dt = f.time_for_advance(1e-4)
    f.advance(dt)
    assert f.depth == pytest.approx(1e-4, rel=1e-12)
    assert f.crossing_time(1e-4) == pytest.approx(dt, rel=1e-12)


def test_model_front_crossing_times_and_advance_match_closed_form():
    integ = FrontIntegrator(0.15, 40e-6, 0.01, 0.0723, math.radians(64.3), 1e-3)
    f = ModelFront(integ)
    r_c, eps = 10e-6, 0.15
    dt = f.time_for_advance(50e-6, r_c, eps)
    f.advance(dt, r_c, eps)
    assert f.depth == pytest.approx(50e-6, rel=1e-10)
    assert f.depth == pytest.approx(float(integ.closed_form(dt, r_c, eps)), rel=1e-12)
    # L^2 is linear in time within the step: the crossing time of 25 um is a quarter of the step
    assert f.crossing_time(25e-6) == pytest.approx(dt / 4, rel=1e-10)
    s = f.state()
    g = ModelFront(FrontIntegrator(0.15, 40e-6, 0.01, 0.0723, math.radians(64.3), 1e-3))
    g.restore(s)
    assert g.depth == f.depth and g.time == f.time


def _pack():
    mats = params.load_materials()
    materials = [(mats[m].diffusivity, mats[m].q_max, mats[m].true_density) for m in ("PH101", "CCS")]
    r0 = np.array([40e-6, 35e-6, 27e-6, 30e-6])
    return ParticleSwelling(r0, [0, 0, 1, 1], materials, 1000.0), materials, r0


def test_particle_swelling_is_exact_for_constant_fw_and_any_update_length():
    sw, materials, r0 = _pack()
    sw.f_w = np.array([0.5, 1.0, 0.3, 0.8])
    sw.wet_particles(np.array([True, True, True, False]), np.array([0.0, 0.2, 0.1, 0.0]))
    for a, b in [(0.0, 0.05), (0.05, 0.6), (0.6, 2.0)]:  # uneven updates, one starting before a particle is wet
        sw.advance(a, b)
    r = sw.radii()
    for k, (mi, t0) in enumerate([(0, 0.0), (0, 0.2), (1, 0.1)]):
        D, q, rho = materials[mi]
        assert r[k] == pytest.approx(float(radius(2.0 - t0, r0[k], D, q, rho, 1000.0, sw.f_w[k])), rel=1e-10)
    assert r[3] == r0[3]


def test_choose_interval_respects_every_bound():
    sw, _, r0 = _pack()
    front = PowerLawFront(PowerLaw.from_mm(0.2395, 0.547))
    depth = np.array([10e-6, 60e-6, 120e-6, 400e-6])
    kw = dict(radius_step=0.05, front_step=79e-6, dt_max=0.5, dt_min=1e-4)
    dt = choose_interval(front, sw, depth, **kw)
    # front bound: L(dt) <= 79 um; the particles within reach (10 and 60 um deep) bound dt by their onset rate
    assert front.law.depth(dt) <= 79e-6 * (1 + 1e-12)
    onset = sw.relative_rate(np.array([True, True, False, False]), at_onset=True).max()
    assert dt == pytest.approx(min(front.law.time_to_depth(79e-6), 0.05 / onset), rel=1e-12)
    # a CCS particle within reach swells ~6x faster at onset and shortens the step
    dt_ccs = choose_interval(front, sw, np.array([10e-6, 60e-6, 70e-6, 400e-6]), **kw)
    assert dt_ccs == pytest.approx(
        0.05 / sw.relative_rate(np.array([True, True, True, False]), at_onset=True).max(), rel=1e-12
    )
    assert choose_interval(front, sw, depth, **dict(kw, dt_max=1e-3)) == pytest.approx(1e-3)
    assert choose_interval(front, sw, depth, **kw, until=1e-3) == pytest.approx(1e-3)
    assert choose_interval(front, sw, np.full(4, 10.0), **dict(kw, front_step=1.0)) == pytest.approx(
        0.5
    )  # nothing in reach
    # per-particle bounds (radius_step_minor): a 4x looser bound on that CCS particle alone
    rates = sw.relative_rate(np.array([True, True, True, False]), at_onset=True)
    per = np.array([0.05, 0.05, 0.2, 0.05])
    dt_per = choose_interval(front, sw, np.array([10e-6, 60e-6, 70e-6, 400e-6]), **dict(kw, radius_step=per))
    assert dt_per == pytest.approx(min(front.law.time_to_depth(79e-6), float(np.min(per[:3] / rates))), rel=1e-12)
    assert dt_per > dt_ccs
    # what the bound is for, checked on the swelling itself (not on the rate formula): particles wetted at the
    # start of the interval grow by at most radius_step over it; the onset rate is the fastest, so the bound is
    # conservative by how much the growth slows within the step (the CCS particle under its 4x bound reaches 72 %)
    for d, step, chosen in (
        (np.array([10e-6, 60e-6, 70e-6, 400e-6]), 0.05, dt_ccs),
        (np.array([10e-6, 60e-6, 70e-6, 400e-6]), per, dt_per),
    ):
        fresh, _, _ = _pack()
        reach = d <= front.law.depth(chosen) + 79e-6
        fresh.wet_particles(reach, 0.0)
        fresh.advance(0.0, chosen)
        grown = fresh.radii() / r0 - 1.0
        limit = np.broadcast_to(step, r0.shape)
        assert np.all(grown[reach] <= limit[reach] * (1 + 1e-9))
        assert np.max(grown[reach] / limit[reach]) > 0.7


def test_relaxation_converges_on_the_ratio_or_below_the_force_floor():
    tol, floor = 0.04, 1e-4  # [-], [N]
    # the ratio criterion alone, whatever the residual (not even needed)
    assert relaxation_converged(0.039, None, tol, floor)
    assert relaxation_converged(0.039, 1.0, tol, 0.0)
    # a loose tablet: ratio above tol, but the residual is far below tol x floor
    assert relaxation_converged(0.07, 1e-7, tol, floor)
    # the floor is strict and scales with tol (halving tol halves the absolute bound too)
    assert not relaxation_converged(0.07, tol * floor, tol, floor)
    assert relaxation_converged(0.07, 0.999 * tol * floor, tol, floor)
    assert not relaxation_converged(0.07, 0.6 * tol * floor, tol / 2, floor)
    # floor 0 (disabled) or residual unknown: only the ratio counts
    assert not relaxation_converged(0.07, 1e-12, tol, 0.0)
    assert not relaxation_converged(0.07, None, tol, floor)


def test_stop_rule_waits_after_the_maximum():
    rule = StopRule(hold=0.5, rel_tol=0.0)
    t = np.linspace(0, 10, 101)
    s = np.minimum(t, 4.0)  # plateau from t = 4
    stops = [rule.update(a, b) for a, b in zip(t, s)]
    first = t[int(np.argmax(stops))]
    assert rule.t_max == pytest.approx(4.0) and first == pytest.approx(6.0)
    # an early dip while the front is still inside the tablet is not the maximum
    early = StopRule(hold=0.5, rel_tol=0.0)
    curve = [0.0, 1.0, 2.0, 1.9, 1.9, 1.9, 1.9]
    assert not any(early.update(t, s, front_done=False) for t, s in enumerate(curve))
    assert early.update(7.0, 1.9, front_done=True)  # once it has passed every particle: t = 7 >= 1.5 t_max = 3


def test_stop_rule_waits_at_least_min_hold_after_a_dip():
    """A thin tablet: the front is through at once and the swelling dips; the rule waits min_hold [s]
    for it to recover."""
    rule = StopRule(hold=0.5, rel_tol=0.0, min_hold=5.0)
    t = np.arange(0.0, 20.0, 0.25)
    s = np.where(t < 0.5, t, 0.5 - 0.1 * (t - 0.5))  # peak at 0.5 s, then a dip
    s = np.where(t >= 3.0, 0.25 + 0.2 * (t - 3.0), s)  # recovery: passes the first peak at t = 4.25 s
    s = np.minimum(s, 2.0)  # the true maximum plateau from t = 11.75 s
    stops = [rule.update(a, b) for a, b in zip(t, s)]
    first = t[int(np.argmax(stops))]
    assert not any(stops[: int(np.searchsorted(t, 5.5))])  # 1.5 t_max = 0.75 s alone would have stopped at the dip
    assert rule.t_max == pytest.approx(11.75) and first == pytest.approx(
        17.75
    )  # max(1.5 t_max, t_max + 5) = 17.625 -> next point


def test_stop_measure_series_front_face_or_two_face_thickness():
    from disintegration.macro import stop_measure_series

    rows = [
        {"time_s": 0.0, "swelling_m": 0.0, "front_probe_z_m": 1.0e-3, "back_probe_z_m": 0.2e-3},
        {"time_s": 1.0, "swelling_m": 3e-6, "front_probe_z_m": 1.003e-3, "back_probe_z_m": 0.199e-3},
        {"time_s": 2.0, "swelling_m": math.nan, "front_probe_z_m": math.nan, "back_probe_z_m": 0.198e-3},
        {
            "time_s": 3.0,
            "swelling_m": 2e-6,
            "thickness_swelling_m": 7e-6,
            "front_probe_z_m": 1.002e-3,
            "back_probe_z_m": 0.195e-3,
        },
    ]
    t, s = stop_measure_series(rows, "front_face")
    assert t == [0.0, 1.0, 2.0, 3.0] and s == [0.0, 3e-6, 0.0, 2e-6]  # NaN counts as 0, as StopRule.update records it
    t, s = stop_measure_series(rows, "thickness")
    # rows without the column (older checkpoints): front - back relative to the first row; with it: the column
    np.testing.assert_allclose(s, [0.0, 4e-6, 0.0, 7e-6], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="back_face"):
        stop_measure_series(rows, "back_face")


def test_resume_may_change_how_long_and_when_to_stop_but_not_the_physics(compact_folder, tmp_path):
    from disintegration.config import RESUME_MAY_CHANGE, resume_conflicts

    before = validate({"state": str(compact_folder), "end_time": 5.0}, source="t").as_dict()
    later = validate(
        {"state": str(compact_folder), "end_time": 9.0, "stop_measure": "thickness", "threads": 2, "extend": 1},
        source="t",
    ).as_dict()
    assert resume_conflicts(before, later) == []
    changed = validate({"state": str(compact_folder), "radius_step": 0.02, "relax_tol": 0.02}, source="t").as_dict()
    assert [k for k, _, _ in resume_conflicts(before, changed)] == ["radius_step", "relax_tol"]
    assert ("radius_step", 0.01, 0.02) in resume_conflicts(before, changed)
    # a parameter the checkpoint predates counts as its default; JSON turns tuples into lists
    old = {k: v for k, v in before.items() if k != "relax_force_floor"}
    assert resume_conflicts(json.loads(json.dumps(old)), before) == []
    off = dict(before, relax_force_floor=0.0)
    assert resume_conflicts(old, off) == [("relax_force_floor", 0.1, 0.0)]
    assert {"end_time", "stop", "stop_measure", "threads"} <= RESUME_MAY_CHANGE and "scheme" not in RESUME_MAY_CHANGE
    # a checkpoint from before porosity_box ran with the thesis's box: resuming it under the new default is refused
    pre = {k: v for k, v in before.items() if k != "porosity_box"}
    assert resume_conflicts(pre, before) == [("porosity_box", "thesis", "in_cylinder")]
    assert resume_conflicts(pre, dict(before, porosity_box="thesis")) == []
    # a break-up checkpoint from before hold_rule ran with the first rule; without break-up no rule applied
    wet = validate({"state": str(compact_folder), "wet_bonds": 1}, source="t").as_dict()
    assert wet["hold_rule"] == "static" and before["hold_rule"] is None
    rt = validate({"state": str(compact_folder), "wet_bonds": 1, "scheme": "realtime"}, source="t").as_dict()
    assert rt["hold_rule"] == "force"  # the static rule needs relaxed packings
    pre_wet = {k: v for k, v in wet.items() if k != "hold_rule"}
    assert resume_conflicts(pre_wet, wet) == [("hold_rule", "pressed", "static")]
    assert resume_conflicts(pre_wet, dict(wet, hold_rule="pressed")) == []
    assert resume_conflicts({k: v for k, v in before.items() if k != "hold_rule"}, before) == []


def test_checkpoint_is_atomic_and_readable(tmp_path):
    arrays = {"tau": np.arange(3.0)}
    ts = pd.DataFrame({"update": [0, 1], "time_s": [0.0, 0.1]})

    def save(path):
        path.write_text("state")

    write_checkpoint(tmp_path, save, arrays, {"t": 0.1}, ts)
    assert latest_checkpoint(tmp_path) == tmp_path / "checkpoint"
    # a crash while writing the next one leaves the previous complete one
    (tmp_path / "checkpoint.tmp").mkdir()
    a, meta, ts2 = read_checkpoint(latest_checkpoint(tmp_path))
    np.testing.assert_array_equal(a["tau"], arrays["tau"])
    assert meta == {"t": 0.1} and ts2.equals(ts)

    def failing(path):
        raise OSError("disk full")

    with pytest.raises(OSError):
        write_checkpoint(tmp_path, failing, arrays, {"t": 0.2}, ts)
    assert read_checkpoint(latest_checkpoint(tmp_path))[1] == {"t": 0.1}


def test_pore_cells_of_a_regular_tetrahedron_of_touching_spheres():
    r = 1e-4
    x = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * r / np.sqrt(2)  # edge 2 r
    np.testing.assert_allclose(solid_angles(x[None]), np.arccos(23 / 27), rtol=1e-12)
    far = x.mean(axis=0) + [0, 0, 10 * r]  # a fifth point: Delaunay needs it only to have a second cell
    cells = pore_cells(np.vstack([x, far]), np.full(5, r))
    k = int(np.argmin(np.linalg.norm(cells.barycentre - x.mean(axis=0), axis=1)))
    assert cells.inscribed_radius[k] == pytest.approx(r * (np.sqrt(6) / 2 - 1), rel=1e-12)
    volume = (2 * r) ** 3 / (6 * np.sqrt(2))
    assert cells.volume[k] == pytest.approx(volume, rel=1e-12)
    assert cells.porosity[k] == pytest.approx(1 - 4 * np.arccos(23 / 27) * r**3 / 3 / volume, rel=1e-12)


def test_solid_angles_around_interior_points_close_the_sphere():
    rng = np.random.default_rng(3)
    x = rng.random((300, 3))
    cells = pore_cells(x, np.full(300, 0.01), min_volume_fraction=0.0)
    om = np.bincount(cells.vertices.ravel(), solid_angles(x[cells.vertices]).ravel(), minlength=300)
    inner = np.all((x > 0.25) & (x < 0.75), axis=1)
    np.testing.assert_allclose(om[inner], 4 * np.pi, rtol=1e-9)
    # cells tile the hull: their volumes add up to its volume
    from scipy.spatial import ConvexHull

    assert cells.volume.sum() == pytest.approx(ConvexHull(x).volume, rel=1e-9)


def test_replaying_a_stop_rule_stops_where_the_live_rule_did():
    from disintegration.macro import replay_stop

    t = np.arange(0.0, 30.0, 0.25)
    s = 1.0 - np.exp(-t / 3.0)  # a swelling curve rising to a plateau
    done = t >= 4.0  # the front is through at 4 s
    live = StopRule(hold=0.5, rel_tol=0.01, min_hold=2.0)
    k_live = next(k for k in range(len(t)) if live.update(t[k], s[k], done[k]))
    k = replay_stop(t, s, done, StopRule(hold=0.5, rel_tol=0.01, min_hold=2.0))
    assert k == k_live and t[k] >= max(1.5 * live.t_max, live.t_max + 2.0)
    assert replay_stop(t[:10], s[:10], done[:10], StopRule(hold=0.5, rel_tol=0.01)) is None  # not yet


def test_the_regular_triangulation_is_delaunay_for_equal_spheres_and_tiles_the_same_hull():
    rng = np.random.default_rng(3)
    x = rng.random((120, 3)) * 1e-3
    equal = np.full(120, 4e-5)
    a, b = pore_cells(x, equal, min_volume_fraction=0.0), pore_cells(x, equal, 0.0, triangulation="regular")
    assert {tuple(sorted(v)) for v in a.vertices} == {tuple(sorted(v)) for v in b.vertices}
    spread = equal * (1.0 + 0.3 * rng.standard_normal(120))  # weights r^2 change which tetrahedra there are
    c, d = pore_cells(x, spread, 0.0), pore_cells(x, spread, 0.0, triangulation="regular")
    assert {tuple(sorted(v)) for v in c.vertices} != {tuple(sorted(v)) for v in d.vertices}
    assert d.volume.sum() == pytest.approx(c.volume.sum(), rel=1e-9)  # both tile the convex hull of the centres
    with pytest.raises(ValueError, match="triangulation must be one of"):
        pore_cells(x, equal, triangulation="power")


def test_the_remaining_wall_time_counts_the_steps_left_at_their_longest():
    from disintegration.macro import remaining_wall_s

    assert remaining_wall_s(5.0, 25.0, 0.1, 0.5) == pytest.approx(100.0)  # 200 steps of 0.5 s
    assert remaining_wall_s(25.0, 25.0, 0.1, 0.5) == 0.0 and remaining_wall_s(30.0, 25.0, 0.1, 0.5) == 0.0


def test_the_expected_end_moves_on_while_the_swelling_keeps_rising():
    from disintegration.macro import StopRule, expected_end_s

    rule = StopRule(hold=0.5, rel_tol=0.01, min_hold=2.0)
    assert expected_end_s(90.0, 1.0, 2.0, None) == 90.0  # stop = "time": the end time
    assert expected_end_s(90.0, math.nan, 2.0, rule) == 90.0  # the front's arrival not known yet
    assert expected_end_s(90.0, 1.0, 2.0, rule) == pytest.approx(4.5)  # 1.5 (1 s + 2 s), nothing measured
    for t in np.arange(0.0, 20.01, 0.5):  # still rising at 20 s: the rule cannot stop before 30 s
        rule.update(t, t, front_done=True)
    assert rule.t_max == pytest.approx(20.0)
    assert expected_end_s(90.0, 1.0, 2.0, rule) == pytest.approx(30.0)
    assert expected_end_s(25.0, 1.0, 2.0, rule) == 25.0  # never past the end time
    short = StopRule(hold=0.05, rel_tol=0.01, min_hold=4.0)
    for t in (0.0, 1.0, 2.0, 3.0):
        short.update(t, t)
    assert expected_end_s(90.0, 0.1, 0.1, short) == pytest.approx(7.0)  # t_max + min_hold wins over 1.05 t_max
    # a maximum that has passed: the earliest stop stays where the rule will stop
    for t in np.arange(20.5, 29.01, 0.5):
        rule.update(t, 20.0 - (t - 20.0))
    assert expected_end_s(90.0, 1.0, 2.0, rule) == pytest.approx(30.0)


def test_a_break_up_run_counts_to_where_the_largest_fragment_s_recent_fall_reaches_the_threshold():
    from disintegration.macro import disintegration_end_s

    assert disintegration_end_s([0.0, 1.0, 2.0], [1.0, 1.0, 1.0], 0.1, 90.0) == 90.0  # nothing breaks yet
    assert disintegration_end_s([5.0], [0.9], 0.1, 90.0) == 90.0  # one point: no rate
    # 1.0 -> 0.8 over 2 s: 0.1 per s, 0.7 still to fall to 0.1, so at 2 s + 7 s
    assert disintegration_end_s([0.0, 1.0, 2.0], [1.0, 0.95, 0.8], 0.1, 90.0) == pytest.approx(9.0)
    assert disintegration_end_s([0.0, 1.0, 2.0], [1.0, 0.95, 0.8], 0.1, 5.0) == 5.0  # never past the end time
    assert disintegration_end_s([0.0, 1.0, 2.0], [1.0, 0.5, 0.05], 0.1, 90.0) == pytest.approx(2.0)  # below: now
    assert disintegration_end_s([0.0, 1.0, 2.0], [0.8, 0.9, 0.85], 0.1, 90.0) == 90.0  # not fallen over the window


def test_the_hold_threshold_is_its_own_parameter_and_a_coarser_relaxation_than_it_resolves_is_refused(compact_folder):
    from disintegration.config import resume_conflicts

    wet = validate({"state": str(compact_folder), "wet_bonds": 1}, source="t").as_dict()
    # the default threshold is what every default-tolerance run used: the relaxation's force resolution
    assert wet["hold_force_fraction"] == pytest.approx(wet["relax_tol"] * wet["relax_force_floor"], rel=1e-12)
    # halving the tolerance leaves it where it is
    half = validate({"state": str(compact_folder), "wet_bonds": 1, "relax_tol": 0.02}, source="t").as_dict()
    assert half["hold_force_fraction"] == wet["hold_force_fraction"]
    with pytest.raises(ParameterError, match=r"hold_force_fraction = 0\.004.*relax_tol x relax_force_floor = 0\.008"):
        validate({"state": str(compact_folder), "wet_bonds": 1, "relax_tol": 0.08}, source="t")
    # without break-up, or with the first rule, the threshold is not used and any tolerance goes
    validate({"state": str(compact_folder), "relax_tol": 0.08}, source="t")
    validate({"state": str(compact_folder), "wet_bonds": 1, "hold_rule": "pressed", "relax_tol": 0.08}, source="t")
    # a checkpoint from before the parameter ran with the threshold following its tolerance
    pre = {k: v for k, v in half.items() if k != "hold_force_fraction"}
    assert resume_conflicts(pre, half) == [("hold_force_fraction", pytest.approx(0.002), 0.004)]
    assert resume_conflicts(pre, dict(half, hold_force_fraction=0.02 * 0.1)) == []


def test_the_remaining_wall_time_keeps_the_recent_step_until_the_front_is_through():
    from disintegration.macro import remaining_wall_s

    # 5 s to the arrival at 0.01 s a step (500 steps), then 10 s at 0.1 s (100 steps), 0.5 s each
    assert remaining_wall_s(5.0, 20.0, 0.1, 0.5, short_until=10.0, recent_step=0.01) == pytest.approx(300.0)
    # the expected end before the arrival: all of it at the recent step
    assert remaining_wall_s(5.0, 8.0, 0.1, 0.5, short_until=10.0, recent_step=0.01) == pytest.approx(150.0)
    # through already, no arrival known, or no recent step: every step left at its longest
    longest = remaining_wall_s(12.0, 20.0, 0.1, 0.5)
    assert remaining_wall_s(12.0, 20.0, 0.1, 0.5, short_until=10.0, recent_step=0.01) == pytest.approx(longest)
    assert remaining_wall_s(5.0, 20.0, 0.1, 0.5, recent_step=0.01) == pytest.approx(75.0)
    assert remaining_wall_s(5.0, 20.0, 0.1, 0.5, short_until=10.0) == pytest.approx(75.0)
    # steps as long as dt_max (the real-time scheme's fixed updates): no change
    assert remaining_wall_s(5.0, 20.0, 0.1, 0.5, short_until=10.0, recent_step=0.1) == pytest.approx(75.0)


def test_the_front_is_through_when_it_reaches_the_swollen_tablets_bottom_or_has_wetted_every_particle():
    from types import SimpleNamespace

    from disintegration.driver import DisintegrationRun
    from disintegration.front_adapters import PowerLawFront
    from liquid.front import PowerLaw

    front = PowerLawFront(PowerLaw(1e-4, 1.0))  # 0.1 mm/s
    front.advance(5.0)  # at 0.5 mm
    run = SimpleNamespace(front=front, h0=1e-3, r_c=math.nan, eps_wet=0.15)
    through = DisintegrationRun._t_through
    row = {"wetted_fraction": 0.4, "tablet_height_m": 1.2e-3}
    assert through(run, row) == pytest.approx(12.0)  # the swollen 1.2 mm, not the dry 1 mm (10 s)
    assert through(run, dict(row, tablet_height_m=0.9e-3)) == pytest.approx(10.0)  # never before the dry height
    assert through(run, dict(row, tablet_height_m=math.nan)) == pytest.approx(10.0)
    assert through(run, dict(row, wetted_fraction=1.0)) == 5.0  # every particle wet: now
