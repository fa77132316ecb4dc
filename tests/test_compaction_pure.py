"""Pure-Python compaction pieces: particle counts (Table 5.4), sizes, loose fill, control quantities,
config validation."""

import math

import numpy as np
import pytest

import compaction
import params
from compaction import config
from params import ParameterError


def test_particle_counts_reproduce_table_5_4_within_3_percent():
    mats, dem = params.load_materials(), params.load_dem()
    for name, f in params.load_formulations().items():
        rho = {m: mats[m].true_density for m in f.components}
        r = {m: dem.psd[m].dem_d50 / 2 for m in f.components}
        counts = compaction.particle_counts(f.components, rho, r, f.porosity)
        for m, n in f.dem_particles.items():
            assert abs(counts[m] / n - 1) < 0.03, (name, m, counts[m], n)


def test_mixture_density_and_volume_bias():
    assert compaction.mixture_density({"a": 0.5, "b": 0.5}, {"a": 1000.0, "b": 2000.0}) == pytest.approx(4000 / 3)
    rng = np.random.default_rng(3)
    r = compaction.thesis_radii(200000, 1.0, 0.18, rng)
    assert np.mean(r**3) == pytest.approx(compaction.solid_volume_bias(0.18), rel=2e-3)
    assert r.min() >= 0.82 and r.max() <= 1.18


def test_lognormal_fit_of_table_5_2():
    ph = params.load_material("PH101")
    dist = compaction.fit_lognormal(ph.d10, ph.d50, ph.d90)
    assert dist.median == pytest.approx(ph.d50, rel=0.05)
    assert dist.quantile(0.1) == pytest.approx(ph.d10, rel=0.05) and dist.quantile(0.9) == pytest.approx(
        ph.d90, rel=0.05
    )
    num = dist.number_from_volume()
    assert num.median == pytest.approx(dist.median * math.exp(-3 * dist.sigma**2))
    # sampled radii: number median of the converted distribution
    r = compaction.measured_radii(100000, dist, np.random.default_rng(0))
    assert np.median(2 * r) == pytest.approx(num.median, rel=0.02)
    with pytest.raises(ValueError):
        compaction.fit_lognormal(3.0, 2.0, 1.0)


def test_loose_fill_has_no_overlaps_and_stays_in_the_die():
    rng = np.random.default_rng(5)
    radii = compaction.thesis_radii(400, 39.5e-6, 0.18, rng)
    c, h = compaction.random_loose_fill(radii, 0.4e-3, 0.3, rng=rng)
    assert h == pytest.approx(compaction.fill_height(radii, 0.4e-3, 0.3))
    d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    assert np.all(d >= (radii[:, None] + radii[None, :]) * (1 - 1e-12))
    assert np.all(np.hypot(c[:, 0], c[:, 1]) + radii <= 0.4e-3 * (1 + 1e-12))
    assert np.all(c[:, 2] - radii >= 0) and np.all(c[:, 2] + radii <= h * (1 + 1e-12))
    with pytest.raises(ValueError):
        compaction.random_loose_fill(radii, 0.4e-3, 0.5)


def test_control_quantities():
    assert compaction.critical_timestep(4e-10, 1.4e5) == pytest.approx(math.sqrt(4e-10 / 1.4e5))
    assert compaction.inertial_number(10.0, 1e-4, 1000.0, 1e6) == pytest.approx(10 * 1e-4 * math.sqrt(1e-3))
    area = math.pi * 1e-6
    # thesis: comp_press = 79.2 MPa per punch goes with sigma = 158.4 MPa in the sum convention
    assert compaction.target_punch_force(158.4e6, area, "sum") == pytest.approx(79.2e6 * area)
    assert compaction.target_punch_force(79.2e6, area, "punch") == pytest.approx(79.2e6 * area)
    assert compaction.reported_pressure(79.2e6 * area, 79.2e6 * area, area, "sum") == pytest.approx(158.4e6)
    assert compaction.reported_pressure(79.2e6 * area, 79.2e6 * area, area, "punch") == pytest.approx(79.2e6)
    assert compaction.cylinder_porosity(0.85 * math.pi, 1.0, 1.0) == pytest.approx(0.15)
    with pytest.raises(ValueError):
        compaction.target_punch_force(1.0, 1.0, "mean")


def test_config_defaults_and_schedules():
    fast = config.validate({})
    assert fast.formulation == "PH101_e15" and fast.pressure == pytest.approx(170e6) and fast.schedule == "fast"
    assert fast.density_scale == 1e4 and fast.unload_speed == pytest.approx(2 * fast.load_speed)
    assert config.predicted_inertial_number(fast) == pytest.approx(fast.load_inertial_number)
    thesis = config.validate({"schedule": "thesis"})
    assert thesis.dt == 1e-8 and thesis.settling_steps == 4_000_000 and thesis.density_scale == 1.0
    assert thesis.load_speed == 0.02 and thesis.unload_speed == 0.04


def test_load_speed_follows_inertial_number():
    """The default speed keeps I fixed: a thin bed (few particles in a wide die) is pressed more slowly."""
    full = config.validate({})
    thin = config.validate({"n_particles": {"PH101": 400}, "die_radius": 0.35e-3})
    assert thin.solid_height < full.solid_height
    assert thin.load_speed / full.load_speed == pytest.approx(thin.solid_height / full.solid_height)
    assert config.predicted_inertial_number(thin) == pytest.approx(config.predicted_inertial_number(full))
    # the nominal solid height is the count rule's: the tablet is sim_height high at the formulation's porosity
    form = params.load_formulation("PH101_e15")
    assert full.solid_height == pytest.approx((1 - form.porosity) * 1e-3, rel=0.01)
    # an explicit speed is kept, and its inertial number checked
    slow = config.validate({"load_speed": 0.01})
    assert slow.load_speed == 0.01 and config.predicted_inertial_number(slow) < full.load_inertial_number


@pytest.mark.parametrize(
    "raw, message",
    [
        ({"formulation": "PH101_e99"}, r"formulation = 'PH101_e99': unknown formulation; allowed: one of"),
        (
            {"pressure_convention": "mean"},
            r"pressure_convention = 'mean': unknown value; allowed: one of \['sum', 'punch'\]",
        ),
        ({"scale": 0.0}, r"scale = 0.0: out of range; allowed: number in \(0, 1\]"),
        ({"load_speed": 5.0}, r"load_speed = 5.0: inertial number .* too large"),
        (
            {"load_inertial_number": 0.02},
            (
                r"load_inertial_number = 0.02: above the allowed inertial number; "
                r"allowed: \(0, max_inertial_number = 0.015\]"
            ),
        ),
        ({"fill_solid_fraction": 0.5}, r"fill_solid_fraction = 0.5: out of range"),
        ({"seed": -1}, r"seed = -1: out of range"),
        ({"colour": 1}, r"colour = 1: unknown parameter"),
        ({"n_particles": {"CCS": 10}}, r"n_particles = .*bad particle counts"),
        ({"record_every": 75}, r"record_every = 75: not a multiple; allowed: a multiple of check_every = 50"),
        ({"state_format": ".vtk"}, r"state_format = '.vtk': unknown value"),
    ],
)
def test_config_errors(raw, message):
    with pytest.raises(ParameterError, match=message):
        config.validate(raw)


def test_thesis_batch_table_rows_validate():
    """params/batch/compaction_thesis.table: every row is a valid compaction configuration."""
    import ast

    lines = [
        ln
        for ln in (params.HERE / "batch" / "compaction_thesis.table").read_text().splitlines()
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    header = lines[0].split()
    rows = [dict(zip(header, ln.split())) for ln in lines[1:]]
    assert [r["description"] for r in rows] == [
        "PH101_e10",
        "PH101_e15",
        "PH101_e22",
        "PH101_CCS2",
        "PH101_CCS5",
        "PH101_CCS8",
    ]
    for r in rows:
        cfg = config.validate({k: ast.literal_eval(v) for k, v in r.items() if k != "description"})
        assert cfg.pressure == params.load_formulation(cfg.formulation).pressure


def test_luding_parameter_sets_and_overrides():
    """dem_params picks the named set per material; k1, kp, phi_f, kc_over_k1 override it
    (the calibration's freedoms)."""
    thesis = config.validate({"formulation": "PH101_CCS5"})
    lud = params.load_dem().luding
    assert thesis.dem_params == "thesis" and set(thesis.luding) == {"PH101", "CCS"}
    for m in ("PH101", "CCS"):
        assert thesis.luding[m] == {
            "k1": lud.k1,
            "kp": lud.kp,
            "kc": lud.kc_over_k1 * lud.k1,
            "ks": lud.ks_over_k1 * lud.k1,
            "phi_f": lud.phi_f,
            "g0": lud.g0,
        }
    assert (thesis.k1, thesis.kp) == (lud.k1, lud.kp)
    over = config.validate({"k1": 2e4, "kp": 3e5, "phi_f": 0.4, "kc_over_k1": 0.2})
    assert over.luding["PH101"] == {"k1": 2e4, "kp": 3e5, "kc": 4e3, "ks": 2e3, "phi_f": 0.4, "g0": 0.0}
    with pytest.raises(
        ParameterError, match=r"dem_params = 'fitted': unknown value; allowed: one of \['thesis', 'calibrated'\]"
    ):
        config.validate({"dem_params": "fitted"})
    with pytest.raises(ParameterError, match=r"k1 = 200000.0: the Luding law needs k1 < kp"):
        config.validate({"k1": 2e5})
    with pytest.raises(ParameterError, match=r"phi_f = 1.5: out of range"):
        config.validate({"phi_f": 1.5})


def test_overlap_measures():
    r = np.array([40e-6, 40e-6, 20e-6])
    pairs = np.array([[0, 1], [1, 2]])
    # reduced radii 2 r1 r2 / (r1 + r2): 40 um and 26.67 um
    assert compaction.mean_overlap_over_radius(pairs, [4e-6, 4e-6], r) == pytest.approx(0.5 * (0.1 + 4 / (80 / 3)))
    assert math.isnan(compaction.mean_overlap_over_radius(np.zeros((0, 2)), [], r))
    # the knee of YADE's Luding law: kp/(kp - k1) PhiF a12 (thesis set: just above the reduced radius)
    assert compaction.luding_knee_overlap(0.999, 1e4, 1.4e5, 40e-6, 40e-6) == pytest.approx(14 / 13 * 0.999 * 40e-6)


def test_translational_kinetic_energy_is_the_rigid_drift_part():
    rng = np.random.default_rng(1)
    m = rng.uniform(1e-6, 2e-6, 50)
    v_int = rng.normal(0, 1e-4, (50, 3))
    v_int -= (m[:, None] * v_int).sum(0) / m.sum()  # no net momentum
    drift = np.array([0.0, 0.0, 4e-4])
    v = v_int + drift
    total = 0.5 * float((m * (v**2).sum(1)).sum())
    internal = 0.5 * float((m * (v_int**2).sum(1)).sum())
    assert compaction.translational_kinetic_energy(m, v) == pytest.approx(0.5 * m.sum() * 16e-8, rel=1e-12)
    assert total - compaction.translational_kinetic_energy(m, v) == pytest.approx(internal, rel=1e-9)
    assert compaction.translational_kinetic_energy(m, v_int) == pytest.approx(0.0, abs=1e-25)


def test_bulk_kinetic_energy_leaves_out_the_drift_and_the_rattlers():
    m = np.full(200, 1e-6)
    v = np.zeros((200, 3))
    v[:, 2] = 4e-4  # the whole tablet drifts upward
    v[7] += (4e-4, 0, 0)  # one loose sphere rolls (1 % of 200 = 2 spheres are left out)
    v[9] -= (0, 3e-4, 0)
    assert compaction.bulk_kinetic_energy(m, v) == pytest.approx(
        0.5 * 1e-6 * 2 * ((4e-4 / 200) ** 2 + (3e-4 / 200) ** 2) * 99, rel=0.05
    )
    assert compaction.bulk_kinetic_energy(m, v) < 1e-3 * 0.5 * float((m * (v**2).sum(1)).sum())
    breathing = np.random.default_rng(0).normal(0, 1e-5, (200, 3))  # every sphere moves: nothing hides it
    assert compaction.bulk_kinetic_energy(m, breathing) > 0.9 * 0.5 * float((m * (breathing**2).sum(1)).sum())


def test_calibrated_batch_table_rows_validate_with_the_calibrated_set():
    """params/batch/compaction_calibrated.table ('=' repeats the cell above, as in yade-batch):
    valid rows of the calibrated set."""
    import ast

    lines = [
        ln
        for ln in (params.HERE / "batch" / "compaction_calibrated.table").read_text().splitlines()
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    header, rows, prev = lines[0].split(), [], None
    for ln in lines[1:]:
        cells = [p if c == "=" else c for c, p in zip(ln.split(), prev or ln.split())]
        rows.append(dict(zip(header, cells)))
        prev = cells
    assert [r["formulation"] for r in rows] == [
        "'PH101_e10'",
        "'PH101_e15'",
        "'PH101_e22'",
        "'PH101_CCS2'",
        "'PH101_CCS5'",
        "'PH101_CCS8'",
    ]
    cal = params.load_dem().luding_calibrated
    for r in rows:
        cfg = config.validate({k: ast.literal_eval(v) for k, v in r.items() if k != "description"})
        assert cfg.dem_params == "calibrated" and len(set(cfg.out for _ in rows)) == 1
        for m, c in cfg.luding.items():
            assert (c["k1"], c["kp"], c["phi_f"]) == (cal[m].k1, cal[m].kp, cal[m].phi_f)
    assert len({r["out"] for r in rows}) == len(rows)


def test_a_die_too_narrow_for_the_voxel_box_is_refused_before_compaction():
    # 0.02 of the thesis's counts: die radius 0.14 mm, and the thesis's 2 D50 per face would leave no box
    with pytest.raises(
        ParameterError,
        match=r"voxel_box_shrink_d50 = 2.0: the shrunk voxel box would be empty; allowed: a value below 1.7",
    ):
        config.validate({"formulation": "PH101_CCS2", "scale": 0.02})
    assert config.validate({"formulation": "PH101_CCS2", "scale": 0.02, "voxel_box_shrink_d50": 0.5})


def test_a_bed_thinner_than_one_d50_is_refused_and_a_count_without_a_die_gets_the_thesis_height():
    """Issue 19: 600 spheres in the default 1 mm die were 0.6 D50 of solid - a layer, not a tablet - and never
    settled after ejection at any pressure."""

    counts = {"PH101": 570, "CCS": 30}
    with pytest.raises(ParameterError, match=r"die_radius = 0.001: the bed would be 48 um of solid \(0.6 D50"):
        config.validate({"formulation": "PH101_CCS5", "n_particles": counts, "die_radius": 1e-3})
    own = config.validate({"formulation": "PH101_CCS5", "n_particles": counts})
    thesis = config.validate({"formulation": "PH101_CCS5"})
    rule = sum(config.run_counts("PH101_CCS5", 1.0)[0].values())
    assert own.die_radius == pytest.approx(thesis.die_radius * math.sqrt(600 / rule))
    assert own.solid_height == pytest.approx(thesis.solid_height, rel=0.1)  # the count's rounding per material
    # scale keeps its own rule (the die area scales with it)
    assert config.validate({"formulation": "PH101_CCS5", "scale": 0.1}).die_radius == pytest.approx(
        thesis.die_radius * math.sqrt(0.1)
    )
