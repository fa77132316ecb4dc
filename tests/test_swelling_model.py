"""Single-particle swelling model (Eq. 4.1-4.4, 5.4-5.5, 5.10-5.12) against analytic and independent results."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import params
import swelling
from swelling.model import SwellingCurve

RHO_W = 1000.0


def test_absorption_ratio_is_one_when_dry():
    r0 = np.array([10e-6, 39e-6, 600e-6])
    assert np.allclose(swelling.absorption_ratio(r0, r0, 1561.0), 1.0, rtol=0, atol=1e-15)


def test_growth_rate_vanishes_at_q_max():
    for q_max, rho in [(1.45, 1561.0), (3.16, 1403.0), (10.04, 1414.0)]:
        r0 = 30e-6
        r_max = swelling.max_radius(r0, q_max, rho)
        q = swelling.absorption_ratio(r_max, r0, rho)
        assert q == pytest.approx(q_max, rel=1e-12)
        assert abs(swelling.growth_rate(r_max, r0, 500e-12, q_max, rho)) < 1e-12 * 500e-12 / r0


def test_growth_rate_matches_eq_4_4_by_hand():
    # dr/dt = f_w D rho_s / (r rho_w) (Qmax - Q)/Q at r = 1.1 r0, CCS
    r0, r, D, q_max, rho, fw = 27e-6, 29.7e-6, 739.75e-12, 3.16, 1403.0, 0.6
    q = 1000 * r**3 / (rho * r0**3) - 1000 / rho + 1
    expected = fw * D * rho / (r * 1000) * (q_max - q) / q
    assert swelling.growth_rate(r, r0, D, q_max, rho, f_w=fw) == pytest.approx(expected, rel=1e-14)


def test_closed_form_capacity_of_ccs_matches_table_4_2():
    ccs = params.load_material("CCS")
    dr = swelling.max_radius(27e-6, ccs.q_max, ccs.true_density) - 27e-6
    # Table 4.2 prints 16.0 um: agreement to the printed digit
    assert abs(dr - 16.0e-6) <= 0.05e-6


def test_closed_form_capacity_of_other_materials_is_not_table_4_2():
    """Table 4.2's delta_r_max of the other materials is a measured value at a finite time on a
    particle that is not exactly D50/2; the closed form at D50/2 differs (documented in docs/validation.md)."""
    rows = {}
    for name, m in params.load_materials().items():
        rows[name] = (swelling.max_radius(m.r50, m.q_max, m.true_density) - m.r50) / m.delta_r_max
    assert rows["CCS"] == pytest.approx(1.0, abs=0.005)
    # the large spheronised MCC grades agree within 7 % (near-spherical particles close to D50)
    for name in ("MCC500", "MCC700", "MCC1000"):
        assert 0.93 < rows[name] < 1.0
    # the fibrous/needle-like PH101, PH102, SSG, L-HPC do not
    for name in ("PH101", "PH102", "SSG", "L-HPC"):
        assert rows[name] > 1.2


@pytest.mark.parametrize(
    "q_max, rho, r0, D",
    [
        (3.16, 1403.0, 27e-6, 739.75e-12),
        (1.45, 1561.0, 39e-6, 396.39e-12),
        (10.04, 1414.0, 27e-6, 231.14e-12),
        (1.19, 1441.0, 331e-6, 194.95e-12),
    ],
)
def test_self_similar_solution_matches_solve_ivp(q_max, rho, r0, D):
    t = np.linspace(0.0, 30.0, 121)
    ref = solve_ivp(
        lambda _t, r: swelling.growth_rate(r, r0, D, q_max, rho),
        (0, t[-1]),
        [r0],
        t_eval=t,
        rtol=1e-12,
        atol=1e-22,
        method="DOP853",
    )
    assert ref.success
    got = swelling.radius(t, r0, D, q_max, rho)
    assert np.max(np.abs(got - ref.y[0]) / ref.y[0]) <= 1e-6


def test_radius_broadcasts_over_many_particles_and_scales_self_similarly():
    m = params.load_material("PH101")
    r0 = np.linspace(20e-6, 60e-6, 1000)
    t = 1.5
    r = swelling.radius(t, r0, m.diffusivity, m.q_max, m.true_density)
    # same tau -> same x, whatever r0 and t
    tau = m.diffusivity * t / r0**2
    r_scaled = swelling.radius(tau * (2 * r0) ** 2 / m.diffusivity, 2 * r0, m.diffusivity, m.q_max, m.true_density)
    assert np.allclose(r_scaled / (2 * r0), r / r0, rtol=1e-12)
    assert r.shape == r0.shape and np.all(np.diff(r / r0) < 0)  # smaller particles swell relatively faster


def test_constant_fw_equals_stretched_time():
    m = params.load_material("CCS")
    r0, t = 27e-6, np.linspace(0, 3, 31)
    a = swelling.radius(t, r0, m.diffusivity, m.q_max, m.true_density, f_w=0.4)
    b = swelling.radius(0.4 * t, r0, m.diffusivity, m.q_max, m.true_density)
    assert np.allclose(a, b, rtol=1e-13)


def test_time_varying_fw_by_accumulated_tau_matches_ode():
    m = params.load_material("CCS")
    r0 = 27e-6
    fw_of_t = lambda t: 0.3 + 0.5 * (t > 0.5) + 0.2 * (t > 1.5)  # noqa: E731
    ref = solve_ivp(
        lambda t, r: swelling.growth_rate(r, r0, m.diffusivity, m.q_max, m.true_density, f_w=fw_of_t(t)),
        (0, 3),
        [r0],
        rtol=1e-12,
        atol=1e-22,
        max_step=1e-3,
    )
    tau = 0.0
    edges = [0.0, 0.5, 1.5, 3.0]
    for a, b in zip(edges[:-1], edges[1:]):
        tau = swelling.advance_tau(tau, b - a, r0, m.diffusivity, fw_of_t(0.5 * (a + b)))
    curve = swelling.curve_for(m.q_max, m.true_density)
    assert curve.radius(tau, r0) == pytest.approx(ref.y[0, -1], rel=1e-6)


def test_curve_inverse_and_limits():
    c = SwellingCurve(q_max=3.16, rho_ratio=1.403)
    x = np.array([1.0, 1.1, 1.3, 1.5, 1.59])
    assert np.allclose(c.x(c.tau_of_x(x)), x, rtol=1e-12)
    assert c.x(0.0) == 1.0
    assert c.x(1e9) == pytest.approx(c.x_max, rel=1e-14)
    assert np.all(np.isfinite(c.x(np.array([1e-15, 1e3, 1e6]))))
    # initial slope dx/dtau = (Q_max - 1) rho_s / rho_w
    eps = 1e-9
    assert (c.x(eps) - 1.0) / eps == pytest.approx(2.16 * 1.403, rel=1e-6)


def test_no_swelling_when_q_max_is_one_and_bad_q_max_rejected():
    assert np.all(swelling.radius(np.array([0.0, 5.0]), 30e-6, 1e-10, 1.0, 1500.0) == 30e-6)
    with pytest.raises(ValueError, match="q_max"):
        swelling.max_radius(30e-6, 0.9, 1500.0)


def test_growth_factor_mass_and_inertia_scaling():
    f = swelling.growth_factor(np.array([1.0, 2.0]), np.array([1.1, 2.4]))
    assert np.allclose(f, [1.1, 1.2])
    assert np.allclose(swelling.scale_mass(np.array([2.0, 3.0]), f), [2.0 * 1.1**3, 3.0 * 1.2**3])
    inertia = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    assert np.allclose(swelling.scale_inertia(inertia, f), inertia * (f**5)[:, None])
    # a sphere's inertia 2/5 m r^2 scales exactly as f^5 with its mass f^3
    m, r = 1.0, 1.0
    assert 0.4 * swelling.scale_mass(m, 1.3) * 1.3**2 == pytest.approx(swelling.scale_inertia(0.4 * m * r**2, 1.3))
    # Eq. 5.10's linearised factor approaches the exact one for small steps
    m_ = params.load_material("PH101")
    r0, t, dt = 39e-6, 0.5, 1e-4
    r_a = swelling.radius(t, r0, m_.diffusivity, m_.q_max, m_.true_density)
    r_b = swelling.radius(t + dt, r0, m_.diffusivity, m_.q_max, m_.true_density)
    f_euler = swelling.growth_factor_euler(
        r_a, swelling.growth_rate(r_a, r0, m_.diffusivity, m_.q_max, m_.true_density), dt
    )
    assert f_euler == pytest.approx(r_b / r_a, rel=1e-8)


def test_radius_by_material_mixes_curves():
    ph, ccs = params.load_material("PH101"), params.load_material("CCS")
    curves = [swelling.curve_for(ph.q_max, ph.true_density), swelling.curve_for(ccs.q_max, ccs.true_density)]
    r0 = np.array([39e-6, 27e-6, 39e-6])
    idx = np.array([0, 1, 0])
    D = np.array([ph.diffusivity, ccs.diffusivity, ph.diffusivity])
    tau = swelling.dimensionless_time(np.array([1.0, 1.0, 0.0]), r0, D)
    r = swelling.radius_by_material(tau, r0, idx, curves)
    assert r[0] == pytest.approx(swelling.radius(1.0, 39e-6, ph.diffusivity, ph.q_max, ph.true_density), rel=1e-13)
    assert r[1] == pytest.approx(swelling.radius(1.0, 27e-6, ccs.diffusivity, ccs.q_max, ccs.true_density), rel=1e-13)
    assert r[2] == 39e-6
    with pytest.raises(ValueError):
        swelling.radius_by_material(tau, r0, np.array([0, 2, 0]), curves)
