"""Liquid-front models and permeability (Eq. 1.1, 1.9, 1.10, 6.1-6.4, Table 5.6)."""

import math

import numpy as np
import pytest

import liquid
import params

GAMMA, THETA, ETA = 0.0723, math.radians(64.3), 1.002e-3


def test_washburn_grows_as_sqrt_t_and_matches_formula():
    t = np.array([1.0, 4.0, 9.0, 16.0])
    L = liquid.washburn(t, 5e-6, GAMMA, THETA, ETA)
    assert np.allclose(L / L[0], np.sqrt(t), rtol=1e-14)
    assert L[0] == pytest.approx(math.sqrt(GAMMA * math.cos(THETA) * 5e-6 / (2 * ETA)), rel=1e-14)


def test_capillary_pressure_young_laplace():
    assert liquid.capillary_pressure(10e-6, GAMMA, THETA) == pytest.approx(0.0723 * math.cos(THETA) / 10e-6, rel=1e-14)
    with pytest.raises(ValueError):
        liquid.capillary_pressure(0.0, GAMMA, THETA)


def test_carman_kozeny_by_hand():
    # (2 * 39 um)^2 * 0.00993 / 180 * 0.15^3 / 0.85^2
    expected = (78e-6) ** 2 * 0.00993 / 180 * 0.003375 / 0.7225
    assert liquid.carman_kozeny(39e-6, 0.15, 0.00993) == pytest.approx(expected, rel=1e-14)
    assert expected == pytest.approx(1.5678e-15, rel=1e-4)
    with pytest.raises(ValueError):
        liquid.carman_kozeny(39e-6, 1.0, 0.01)


def test_front_integrator_with_constant_pore_state_equals_closed_form():
    f = liquid.FrontIntegrator(0.15, 39e-6, 0.00993, GAMMA, THETA, ETA)
    t = np.cumsum(np.full(400, 0.05))
    L = np.array([f.step(0.05, 8e-6, 0.15) for _ in t])
    assert np.allclose(L, f.closed_form(t, 8e-6, 0.15), rtol=1e-12)
    # uneven steps give the same answer
    g = liquid.FrontIntegrator(0.15, 39e-6, 0.00993, GAMMA, THETA, ETA)
    for dt in (0.3, 1.7, 0.01, 3.0):
        g.step(dt, 8e-6, 0.15)
    assert g.depth == pytest.approx(float(f.closed_form(5.01, 8e-6, 0.15)), rel=1e-12)


def test_front_integrator_sums_k_dt_and_uses_current_pc():
    f = liquid.FrontIntegrator(0.2, 40e-6, 0.01, GAMMA, THETA, ETA)
    f.step(1.0, 10e-6, 0.2)
    L = f.step(2.0, 5e-6, 0.1)
    k_int = liquid.carman_kozeny(40e-6, 0.2, 0.01) * 1.0 + liquid.carman_kozeny(40e-6, 0.1, 0.01) * 2.0
    pc = liquid.capillary_pressure(5e-6, GAMMA, THETA)
    assert L == pytest.approx(math.sqrt(2 * pc / (0.2 * ETA) * k_int), rel=1e-14)
    state = f.state()
    h = liquid.FrontIntegrator(0.2, 40e-6, 0.01, GAMMA, THETA, ETA)
    h.restore(state)
    assert h.step(1.0, 5e-6, 0.1) == pytest.approx(f.step(1.0, 5e-6, 0.1), rel=1e-15)


def test_front_integrator_rejects_bad_input():
    with pytest.raises(ValueError, match="eps0"):
        liquid.FrontIntegrator(1.2, 39e-6, 0.01, GAMMA, THETA, ETA)
    with pytest.raises(ValueError, match="dt"):
        liquid.FrontIntegrator(0.15, 39e-6, 0.01, GAMMA, THETA, ETA).step(-1.0, 1e-6, 0.1)


def test_power_laws_of_table_5_6():
    lp = params.load_liquid()
    law = liquid.PowerLaw(lp.power_law["PH101_e22"].a, lp.power_law["PH101_e22"].b)
    # Table 5.6: L [mm] = 0.4646 t^0.5519
    assert law.depth(10.0) == pytest.approx(0.4646e-3 * 10**0.5519, rel=1e-14)
    assert law.time_to_depth(law.depth(7.3)) == pytest.approx(7.3, rel=1e-12)
    assert law.depth(-1.0) == 0.0
    assert liquid.PowerLaw.from_mm(0.4646, 0.5519) == law
    assert set(lp.power_law) == {"PH101_e10", "PH101_e15", "PH101_e22", "PH101_CCS2", "PH101_CCS5", "PH101_CCS8"}


def test_schuchard_berg_reduces_to_washburn_and_saturates():
    t = np.linspace(0, 10, 11)
    assert np.allclose(
        liquid.schuchard_berg(t, 5e-6, 0.0, GAMMA, THETA, ETA), liquid.washburn(t, 5e-6, GAMMA, THETA, ETA), rtol=1e-14
    )
    # with constriction it is Washburn with the integral of (r_h/r_c0)^2
    a_c = 2e-7
    L = liquid.schuchard_berg(10.0, 5e-6, a_c, GAMMA, THETA, ETA)
    k = a_c / 5e-6
    assert L**2 == pytest.approx(
        5e-6 * GAMMA * math.cos(THETA) / (2 * ETA) * (10 - k * 100 + k**2 * 1000 / 3), rel=1e-13
    )
    t_close = 5e-6 / a_c
    assert liquid.schuchard_berg(2 * t_close, 5e-6, a_c, GAMMA, THETA, ETA) == pytest.approx(
        liquid.schuchard_berg(t_close, 5e-6, a_c, GAMMA, THETA, ETA)
    )


def test_cai_yu_tortuosity():
    t = np.array([2.0, 8.0])
    assert np.allclose(liquid.cai_yu(t, 5e-6, 1.0, GAMMA, THETA, ETA), liquid.washburn(t, 5e-6, GAMMA, THETA, ETA))
    assert np.allclose(liquid.cai_yu(t, 5e-6, 2.0, GAMMA, THETA, ETA), liquid.washburn(t, 5e-6, GAMMA, THETA, ETA) / 2)
    with pytest.raises(ValueError):
        liquid.cai_yu(t, 5e-6, 0.5, GAMMA, THETA, ETA)
