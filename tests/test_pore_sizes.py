"""Pore-size distributions, the front split and pores matched between two times (Fig. 5.9, 5.12, 5.13)."""

import numpy as np
import pandas as pd
import pytest

from analysis import pore_sizes as pc
from liquid.pores import PoreSampling

UM = 1e-6


def test_pore_mask_applies_the_thesis_filters():
    r = np.array([10e-6, 99.9e-6, 1e-4, 150e-6, np.nan, -1e-6])
    assert list(pc.pore_mask(r)) == [True, True, False, False, False, False]
    p = np.array([0.2, -0.1, 0.5, 0.6, 0.5, 0.0])
    assert list(pc.pore_mask(np.full(6, 10 * UM), p)) == [True, False, True, False, True, True]
    assert list(pc.pore_mask([50 * UM], rules=PoreSampling(max_pore_radius=40e-6))) == [False]


def test_psd_by_number_and_by_volume():
    # 10, 30, 60 cells in the first three 2.5 um bins, 5 too large for the filter
    r = np.concatenate([np.full(10, 1.25), np.full(30, 3.75), np.full(60, 6.25), np.full(5, 120.0)]) * UM
    psd = pc.pore_size_distribution(r)
    assert list(psd["count"][:3]) == [10, 30, 60] and psd["count"].sum() == 100
    assert psd["fraction"][:3].to_numpy() == pytest.approx([0.1, 0.3, 0.6])
    assert psd["cumulative"].iloc[-1] == pytest.approx(1.0)
    assert psd["density_per_m"][0] == pytest.approx(0.1 / 2.5e-6)
    # pore volume V eps (eps clipped): bin 0 cells carry 3, bin 1 none (negative porosity), bin 2 one unit each
    vol = np.ones(len(r))
    eps = np.concatenate([np.full(10, 3.0), np.full(30, -0.2), np.full(60, 1.0), np.full(5, 1.0)])
    w = pc.void_volume(vol, eps)
    assert w[:10] == pytest.approx(1.0) and np.all(w[10:40] == 0)  # clipped to [0, 1]
    pv = pc.pore_size_distribution(r, weights=w)
    assert pv["fraction"][:3].to_numpy() == pytest.approx([10 / 70, 0, 60 / 70])


def test_front_split_with_a_known_front():
    z = np.array([0.1, 0.2, 0.29, 0.3, 0.31, 0.45, 0.55]) * 1e-3
    zf = 0.3e-3
    assert list(pc.behind_front(z, zf)) == [False, False, False, True, True, True, True]
    assert list(pc.ahead_of_front(z, zf)) == [True, True, True, False, False, False, False]
    assert list(pc.behind_front(z, zf, window=0.2e-3)) == [False, False, False, True, True, True, False]
    assert list(pc.ahead_of_front(z, zf, window=0.15e-3)) == [False, True, True, False, False, False, False]
    r = np.array([10, 20, 30, 40, 50, 60, 200]) * UM  # 200 um dropped by the radius filter
    assert pc.mean_pore_radius(r, pc.behind_front(z, zf)) == pytest.approx(50 * UM)


def two_times(shift, ratio_behind, ratio_ahead, z_front, seed=0):
    """Cells on a jittered grid (spacing 25 um) at t0 and moved by ``shift`` at t; particles move alike."""
    rng = np.random.default_rng(seed)
    g = np.arange(0, 400e-6, 25e-6)
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    c0 = np.column_stack([x.ravel(), y.ravel(), z.ravel()]) + rng.uniform(-3e-6, 3e-6, (g.size**3, 3))
    r0 = rng.uniform(5, 60, len(c0)) * UM
    particles0 = np.column_stack([x.ravel(), y.ravel(), z.ravel()]) + 12.5e-6
    c1 = c0 + shift
    behind = c1[:, 2] >= z_front
    r1 = r0 * np.where(behind, ratio_behind, ratio_ahead)
    return (
        {"cell_centre_m": c0, "cell_radius_m": r0, "position_m": particles0},
        {"cell_centre_m": c1, "cell_radius_m": r1, "position_m": particles0 + shift},
        behind,
    )


def test_advection_carries_points_with_a_uniform_translation():
    rng = np.random.default_rng(1)
    p0 = rng.uniform(0, 1e-3, (200, 3))
    pts = rng.uniform(0.2e-3, 0.8e-3, (50, 3))
    shift = np.array([5e-6, -2e-6, 40e-6])
    assert pc.advect(pts, p0, p0 + shift) == pytest.approx(pts + shift, abs=1e-15)


def test_matching_needs_advection_when_the_tablet_rises_more_than_the_tolerance():
    shift = np.array([0.0, 0.0, 30e-6])  # more than the 12.5 um default tolerance
    a, b, _ = two_times(shift, 0.8, 0.8, z_front=-1.0)
    n = len(a["cell_radius_m"])
    assert pc.default_match_distance(a["cell_centre_m"]) == pytest.approx(12.5e-6, rel=0.2)
    raw0, raw1 = pc.match_pores(a["cell_centre_m"], b["cell_centre_m"])
    assert np.mean(raw0 == raw1) < 0.1  # positions alone pair a cell with its lower neighbour's successor
    i0, i1 = pc.match_pores(
        a["cell_centre_m"], b["cell_centre_m"], particles0=a["position_m"], particles1=b["position_m"]
    )
    assert len(i0) == n and np.array_equal(i0, i1)  # every cell found its own successor
    pairs = pc.matched_pores(a, b)
    assert pairs["ratio"].to_numpy() == pytest.approx(0.8)
    assert pc.pore_size_ratio(pairs["r0_m"], pairs["r_m"]) == pytest.approx(0.8)


def test_ratio_behind_the_front_and_by_height():
    zf = 0.25e-3
    shift = np.array([0.0, 0.0, 20e-6])
    a, b, behind = two_times(shift, 0.7, 1.1, zf)
    pairs = pc.matched_pores(a, b)
    assert len(pairs) == len(a["cell_radius_m"])
    ratio, n = pc.ratio_behind_front(pairs, zf, window=0.1e-3)
    z1 = b["cell_centre_m"][:, 2]
    assert ratio == pytest.approx(0.7) and n == int(np.sum((z1 >= zf) & (z1 <= zf + 0.1e-3)))
    small = pc.small_pores(pairs)
    assert small["r0_m"].max() < 30 * UM and len(small) == int(np.sum(a["cell_radius_m"] < 30 * UM))
    slabs = pc.ratio_by_height(small, 25e-6, z_range=(0.0, 0.45e-3))
    above = slabs["z_lo_m"] >= zf + 5e-6  # slabs wholly behind the front (jitter 3 um)
    below = slabs["z_hi_m"] <= zf - 5e-6
    assert slabs.loc[above, "ps_ratio"].to_numpy() == pytest.approx(0.7)
    assert slabs.loc[below, "ps_ratio"].to_numpy() == pytest.approx(1.1)
    assert slabs["n"].sum() == len(small)


def test_matching_drops_cells_without_partner_and_large_pores():
    c0 = np.array([[0, 0, 0], [100e-6, 0, 0], [200e-6, 0, 0]], float)
    c1 = np.array([[1e-6, 0, 0], [200e-6, 60e-6, 0], [201e-6, 0, 0]], float)
    i0, i1 = pc.match_pores(c0, c1, max_distance=10e-6)
    assert list(i0) == [0, 2] and list(i1) == [0, 2]  # the middle cell moved too far
    cells0 = {"cell_centre_m": c0, "cell_radius_m": np.array([10, 10, 120]) * UM}
    cells1 = {"cell_centre_m": c1, "cell_radius_m": np.array([9, 10, 90]) * UM}
    pairs = pc.matched_pores(cells0, cells1, max_distance=10e-6)
    assert list(pairs["i0"]) == [0] and pairs["ratio"].iloc[0] == pytest.approx(0.9)  # 120 um fails the < 100 um filter
    assert pc.pore_size_ratio([], []) != pc.pore_size_ratio([], [])  # nan when nothing matched
    empty = pc.ratio_by_height(pd.DataFrame({"z_m": [], "r0_m": [], "r_m": [], "ratio": []}), 1e-5)
    assert len(empty) == 0
