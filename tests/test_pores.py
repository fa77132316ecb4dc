"""Pore sampling of the chapter-6 front model (section 6.2.2, Appendix A.2.2) on synthetic cells."""

import numpy as np
import pytest

import liquid
import params


def cells():
    z = np.linspace(0.0, 1e-3, 101)  # one cell every 10 um from the bottom (0) to the top (1 mm)
    radius = np.where(z > 0.5e-3, 8e-6, 4e-6)
    radius[50] = 150e-6  # an outlier above the 100 um cap
    porosity = np.where(z > 0.7e-3, 0.3, 0.1)
    porosity[95] = -0.2  # overlap-biased cell, filtered out
    porosity[96] = 0.8  # above the 0.5 filter
    return z, radius, porosity


def test_rules_come_from_params():
    """The liquid.toml rules equal the coded defaults, and from_params really reads the record it is given."""
    import types

    record = params.load_liquid().front_model
    rules = liquid.PoreSampling.from_params(record)
    default = liquid.PoreSampling()
    for k in default.__dataclass_fields__:
        assert getattr(rules, k) == pytest.approx(getattr(default, k), rel=1e-12)
    changed = types.SimpleNamespace(**{k: 2.5 * getattr(record, k) for k in default.__dataclass_fields__})
    other = liquid.PoreSampling.from_params(changed)
    for k in default.__dataclass_fields__:
        assert getattr(other, k) == pytest.approx(2.5 * getattr(default, k), rel=1e-12)


def test_pore_radius_ahead_of_the_front():
    z, r, _ = cells()
    # L = 0.3 mm: front at z = 0.7 mm, window 0.6-0.7 mm, all cells there have 8 um
    assert liquid.pore_radius_ahead(z, r, 1e-3, 0.3e-3) == pytest.approx(8e-6)
    # L = 0.455 mm: window 0.445-0.545 mm holds cells 0.45 ... 0.54 mm: four of 8 um (above 0.5 mm),
    # five of 4 um, and the 150 um outlier at 0.50 mm, which the 100 um cap drops
    assert liquid.pore_radius_ahead(z, r, 1e-3, 0.455e-3) == pytest.approx((4 * 8e-6 + 5 * 4e-6) / 9)
    assert np.isnan(liquid.pore_radius_ahead(z, r, 1e-3, 2e-3))


def test_wetted_porosity_filters_and_initial_value():
    z, r, p = cells()
    assert liquid.wetted_porosity(z, p, r, 1e-3, 0.2e-3, eps0=0.15) == 0.15  # L <= 0.25 mm
    eps = liquid.wetted_porosity(z, p, r, 1e-3, 0.3e-3, eps0=0.15)
    wet = (z >= 0.7e-3 - 1e-12) & (p >= 0) & (p <= 0.5)
    assert eps == pytest.approx(p[wet].mean())
    assert 0.1 < eps <= 0.3 + 1e-12


def test_front_pore_state_freezes_near_the_bottom():
    z, r, _ = cells()
    state = liquid.FrontPoreState(thickness=1e-3)
    assert state.update(z, r, 1e-3, 0.3e-3) == pytest.approx(8e-6)
    frozen = state.update(z, r, 1e-3, 0.85e-3)  # within 0.2 mm of the bottom
    assert frozen == pytest.approx(8e-6)
    state2 = liquid.FrontPoreState(thickness=1e-3)
    assert state2.update(z, r, 1e-3, 0.7e-3) == pytest.approx(4e-6)
