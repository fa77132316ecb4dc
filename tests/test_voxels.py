"""Voxel images, cumulative porosity maps and profiles against packings with analytic answers (Fig. 5.10-5.11)."""

import numpy as np
import pandas as pd
import pytest

from measures import voxels

H = 1e-6  # voxel edge [m]


def sc_lattice(n, spacing, radius, lo):
    """Simple-cubic lattice of n^3 spheres whose centres sit on voxel centres of a box starting at ``lo``."""
    g = np.arange(n) * spacing + spacing / 2 + H / 2
    x, y, z = np.meshgrid(lo[0] + g, lo[1] + g, lo[2] + g, indexing="ij")
    return np.column_stack([x.ravel(), y.ravel(), z.ravel()]), np.full(n**3, radius)


def brute_force_void(centres, radii, lo, shape):
    """Voxel-centre sampling done the slow, obvious way (the convention void_image must follow)."""
    axes = [lo[k] + (np.arange(shape[k]) + 0.5) * H for k in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    pts = np.stack([X, Y, Z], axis=-1)
    solid = np.zeros(shape, bool)
    for c, r in zip(centres, radii):
        solid |= np.sum((pts - c) ** 2, axis=-1) <= (r + 1e-12) ** 2
    return ~solid


@pytest.mark.parametrize("r_vox", [10, 20])
def test_simple_cubic_lattice_porosity(r_vox):
    # touching spheres, a = 2r: porosity 1 - pi/6 = 0.4764. Voxel-centre sampling of a ball of
    # r voxels misses/gains less than 0.5 % of its volume at r >= 10 (Gauss-type lattice count).
    a = 2 * r_vox * H
    lo = np.array([-3e-5, 1e-5, 2e-5])
    c, r = sc_lattice(3, a, r_vox * H, lo)
    void = voxels.void_image(c, r, lo, lo + 3 * a, H)
    assert void.shape == (6 * r_vox,) * 3
    assert voxels.porosity(void) == pytest.approx(1 - np.pi / 6, abs=0.005)


def test_void_image_is_voxel_centre_sampling():
    lo = np.zeros(3)
    rng = np.random.default_rng(4)
    c = rng.uniform(0, 24e-6, (6, 3))
    c = (np.floor(c / H) + 0.5) * H  # centres on voxel centres: no snapping ambiguity
    r = rng.integers(3, 7, 6) * H
    shape = voxels.grid_shape(lo, np.full(3, 24e-6), H)
    got = voxels.void_image(c, r, lo, np.full(3, 24e-6), H)
    assert np.array_equal(got, brute_force_void(c, r, lo, shape))  # exact, including spheres cut by the faces


def test_radii_are_rounded_to_whole_voxels():
    # PoreSpy's insertion works in integer voxels: 15.4 voxels becomes 15 (documented discretisation).
    lo, hi = np.zeros(3), np.full(3, 40e-6)
    c = np.array([[20.5e-6] * 3])
    assert np.array_equal(voxels.void_image(c, [15.4e-6], lo, hi, H), voxels.void_image(c, [15.0e-6], lo, hi, H))


def test_single_sphere_in_a_box_porosity_and_profile():
    L, r, zc = 40e-6, 15e-6, 20.5e-6
    lo, hi = np.zeros(3), np.full(3, L)
    void = voxels.void_image([[zc, zc, zc]], [r], lo, hi, H)
    assert voxels.porosity(void) == pytest.approx(1 - 4 / 3 * np.pi * r**3 / L**3, abs=1e-3)
    prof = voxels.porosity_profile(void, lo[2], H)
    assert list(prof.columns) == ["z_m", "porosity"]
    assert prof["z_m"].to_numpy() == pytest.approx((np.arange(40) + 0.5) * H)
    rho2 = np.clip(r**2 - (prof["z_m"].to_numpy() - zc) ** 2, 0, None)
    exact = 1 - np.pi * rho2 / L**2
    # a pixelised disk of radius rho differs from pi rho^2 by less than half its perimeter plus one
    # voxel (at the poles the slice is a single voxel where the exact disk has zero area)
    bound = (np.pi * np.sqrt(rho2) * H + H**2) / L**2 + 1e-12
    assert np.all(np.abs(prof["porosity"].to_numpy() - exact) <= bound)


def test_cumulative_maps_of_a_lattice_match_the_column_chords():
    # map along z of an SC lattice (a = 2r): a column at lateral distance rho from a sphere-column
    # axis is solid over 2 sqrt(r^2 - rho^2) of every period a; sampled at voxel centres that is
    # 2 floor(sqrt(r^2 - rho^2)) + 1 voxels (capped at a, touching spheres share a voxel).
    r_vox, n = 8, 2
    a = 2 * r_vox
    lo = np.zeros(3)
    c, r = sc_lattice(n, a * H, r_vox * H, lo)
    void = voxels.void_image(c, r, lo, lo + n * a * H, H)
    maps = voxels.cumulative_porosity_maps(void)
    assert maps["z"].shape == (n * a, n * a) and maps["x"].shape == (n * a, n * a)
    i = np.arange(n * a)
    d = np.abs(((i + 0.5) % a) - (a / 2 + 0.5))  # voxel offset from the nearest sphere axis
    rho2 = d[:, None] ** 2 + d[None, :] ** 2
    chord = np.where(rho2 <= r_vox**2, 2 * np.floor(np.sqrt(np.clip(r_vox**2 - rho2, 0, None)) + 1e-9) + 1, 0)
    discrete = 1 - np.minimum(chord, a) / a
    for ax in "xyz":
        assert np.allclose(maps[ax], discrete)  # same for every axis by symmetry
    analytic = 1 - 2 * np.sqrt(np.clip(r_vox**2 - rho2, 0, None)) / a
    assert np.max(np.abs(maps["z"] - analytic)) <= 1.0 / a + 1e-12  # within one voxel per period
    assert maps["z"].mean() == pytest.approx(voxels.porosity(void))


def test_central_cuboid_is_the_thesis_cuboid_for_the_thesis_tablet():
    lo, hi = voxels.central_cuboid(1e-3, 1e-3, [0, 0, 0.5e-3])
    assert hi - lo == pytest.approx([1.4e-3, 1.4e-3, 0.8e-3])
    assert (lo + hi) / 2 == pytest.approx([0, 0, 0.5e-3])
    lo2, hi2 = voxels.central_cuboid(0.5e-3, 0.4e-3, [0, 0, 0])
    assert hi2 - lo2 == pytest.approx([0.7e-3, 0.7e-3, 0.32e-3])  # scaled with the tablet


def test_tablet_centre_uses_the_reference_surface():
    p = np.array([[0, 0, 1e-4], [1e-4, 0, 3e-4], [-1e-4, 0, 5e-4]])
    r = np.full(3, 5e-5)
    assert voxels.tablet_centre(p, r) == pytest.approx([0, 0, 3e-4])
    assert voxels.tablet_centre(p, r, z_top=7.5e-4) == pytest.approx([0, 0, 4e-4])


def test_convergence_table_and_choice():
    lo = np.zeros(3)
    c, r = sc_lattice(2, 40e-6, 20e-6, lo)
    t = voxels.convergence(c, r, lo, lo + 80e-6, [4e-6, 1e-6, 2e-6])
    assert list(t["voxel_size_m"]) == [1e-6, 2e-6, 4e-6]
    assert t["diff_to_finest_pp"].iloc[0] == 0.0
    assert t["porosity"].iloc[0] == pytest.approx(1 - np.pi / 6, abs=0.003)
    table = pd.DataFrame({"voxel_size_m": [1, 2, 3, 4, 5], "diff_to_finest_pp": [0, 0.1, -0.2, 0.4, 0.1]})
    assert voxels.coarsest_converged(table, 0.25) == 3  # 5 is within again, but 4 is not
    assert voxels.coarsest_converged(table, 0.5) == 5


def test_grid_shape_rejects_a_box_below_one_voxel():
    with pytest.raises(ValueError, match="smaller than one voxel"):
        voxels.grid_shape([0, 0, 0], [1e-7, 1e-5, 1e-5], 1e-6)


def test_box_outside_a_cylinder_against_the_closed_form():
    import math

    from measures.voxels import box_outside_fraction, porosity_inside_cylinder

    R = 1.0e-3
    for a in (
        0.75e-3,
        0.85e-3,
        1.0e-3,
    ):  # square half-widths >= R / sqrt(2) (the closed form): corners just out, thesis scale, the whole square
        inside = math.pi * R**2 - 4 * (R**2 * math.acos(min(a / R, 1.0)) - a * math.sqrt(max(R**2 - a**2, 0.0)))
        assert box_outside_fraction((-a, -a), (a, a), (0.0, 0.0), R) == pytest.approx(1 - inside / (4 * a**2), abs=2e-3)
    assert box_outside_fraction((-0.5e-3, -0.5e-3), (0.5e-3, 0.5e-3), (0.0, 0.0), R) == 0.0  # a < R / sqrt(2)
    # the axis need not be the origin: the same box shifted with it
    shift = np.array([3e-3, -2e-3])
    assert box_outside_fraction(shift - 0.85e-3, shift + 0.85e-3, shift, R) == pytest.approx(
        box_outside_fraction((-0.85e-3,) * 2, (0.85e-3,) * 2, (0, 0), R), abs=1e-12
    )
    # a box porosity of 17.2 % with 5.6 % of it outside the tablet: 12.3 % inside
    assert porosity_inside_cylinder(0.172, 0.056) == pytest.approx((0.172 - 0.056) / 0.944, rel=1e-12)
    assert math.isnan(porosity_inside_cylinder(0.5, 1.0))
