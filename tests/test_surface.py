"""Available wetted surface f_w (Eq. 5.6-5.9) from contact data."""

import numpy as np
import pytest

import swelling


def test_two_equal_spheres_with_known_overlap():
    centres = np.array([[0.0, 0.0, 0.0], [1.8, 0.0, 0.0]])
    radii = np.array([1.0, 1.0])
    cp = np.array([[0.9, 0.0, 0.0]])  # contact point midway in the overlap
    fw = swelling.available_surface_fraction(centres, radii, [[0, 1]], cp)
    # cap height h = r - d/2 = 0.1, cap area 2 pi r h = 0.2 pi, sphere 4 pi
    assert np.allclose(fw, [0.95, 0.95], rtol=0, atol=1e-14)


def test_unequal_spheres_each_side_gets_its_own_cap():
    centres = np.array([[0.0, 0.0, 0.0], [1.4, 0.0, 0.0]])
    radii = np.array([1.0, 0.5])
    pen = 1.5 - 1.4
    cp = np.array([[1.0 - pen / 2, 0.0, 0.0]])  # ScGeom convention
    fw = swelling.available_surface_fraction(centres, radii, [[0, 1]], cp)
    assert fw[0] == pytest.approx(1 - 2 * np.pi * 1.0 * 0.05 / (4 * np.pi * 1.0), abs=1e-14)
    assert fw[1] == pytest.approx(1 - 2 * np.pi * 0.5 * 0.05 / (4 * np.pi * 0.25), abs=1e-14)


def test_every_contact_counts_including_the_last():
    # a sphere with six identical contacts: the appendix loop would skip the last one
    c = np.zeros((7, 3))
    dirs = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    c[1:] = 1.9 * dirs
    radii = np.ones(7)
    ids = [[0, k] for k in range(1, 7)]
    cps = 0.95 * dirs
    fw = swelling.available_surface_fraction(c, radii, ids, cps)
    assert fw[0] == pytest.approx(1 - 6 * 2 * np.pi * 0.05 / (4 * np.pi), abs=1e-14)
    assert np.allclose(fw[1:], 1 - 2 * np.pi * 0.05 / (4 * np.pi))


def test_caps_clipped_and_fw_bounded():
    # contact point outside the sphere contributes nothing; a huge overlap clips f_w at 0
    centres = np.array([[0.0, 0, 0], [3.0, 0, 0], [0.1, 0, 0]])
    radii = np.array([1.0, 1.0, 1.0])
    ids = [[0, 1], [0, 2]]
    cps = [[1.5, 0, 0], [0.05, 0, 0]]
    h = swelling.cap_heights(centres, radii, ids, cps)
    assert np.all(h >= 0) and h[0, 0] == 0.0
    fw = swelling.available_surface_fraction(centres, radii, ids, cps)
    assert np.all((fw >= 0) & (fw <= 1))
    assert fw[1] == 1.0


def test_thesis_rules_halve_near_the_box_and_replace_negatives_by_mean():
    rng = np.random.default_rng(0)
    n = 200
    centres = rng.uniform(0, 10, (n, 3))
    radii = np.full(n, 0.5)
    # give particle 0 an impossible overlap so its raw f_w is negative
    ids = np.array([[0, 1], [0, 2], [0, 3]])
    cps = np.repeat(centres[[0]], 3, axis=0)  # contact points at the centre: h = r for particle 0
    fw = swelling.available_surface_fraction(centres, radii, ids, cps, thesis_rules=True, edge_width=2.0)
    lo, hi = (centres - 0.5).min(0), (centres + 0.5).max(0)
    near = np.any((centres - 2.0 < lo) | (centres + 2.0 > hi), axis=1)
    raw = 1 - swelling.cap_area_sum(centres, radii, ids, cps) / (4 * np.pi * radii**2)
    raw_half = np.where(near, raw / 2, raw)
    assert raw_half[0] < 0
    assert fw[0] == pytest.approx(raw_half[raw_half > 0].mean())
    assert np.allclose(fw[1:], raw_half[1:])
    plain = swelling.available_surface_fraction(centres, radii, ids, cps)
    assert plain[0] == 0.0


def test_shape_errors():
    with pytest.raises(ValueError):
        swelling.available_surface_fraction(np.zeros((3, 3)), np.ones(2), [[0, 1]], [[0, 0, 0]])
    with pytest.raises(ValueError):
        swelling.cap_heights(np.zeros((2, 3)), np.ones(2), [[0, 1], [0, 1]], [[0, 0, 0]])
