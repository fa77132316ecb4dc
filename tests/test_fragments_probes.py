"""Fragments of the contact graph and THz-style probe particles on synthetic packings."""

import numpy as np
import pytest

from measures import fragments, probes


def test_fragments_released_and_largest():
    # chain 0-1-2-3, pair 4-5, singles 6 and 7
    pairs = [[0, 1], [1, 2], [2, 3], [4, 5]]
    mat = [0, 0, 0, 1, 0, 1, 1, 0]
    s = fragments.fragment_summary(8, pairs, material_index=mat)
    assert s["fragments"] == 4
    assert s["largest_fraction"] == pytest.approx(4 / 8)
    assert s["released_fraction"] == pytest.approx(2 / 8)
    assert s["released_fraction_by_material"] == pytest.approx([1 / 5, 1 / 3])  # particle 7 of five, 6 of three
    assert list(np.flatnonzero(s["in_largest"])) == [0, 1, 2, 3]
    assert list(fragments.fragment_size_distribution(s["labels"])) == [4, 2, 1, 1]
    vol = np.array([1, 1, 1, 1, 10, 10, 1, 1.0])
    assert fragments.fragment_summary(8, pairs, volumes=vol)["largest_fraction"] == pytest.approx(20 / 26)


def test_probe_selection_and_attached_height():
    d = 1e-4
    # a 11 x 11 x 5 lattice of spacing d centred on the axis
    g = np.arange(-5, 6) * d
    x, y, z = np.meshgrid(g, g, np.arange(5) * d, indexing="ij")
    pos = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    front, back = probes.select_probes(pos, d)
    assert len(front) == 7 * 7 * 2 and np.all(
        pos[front, 2] >= 3 * d - 1e-15
    )  # |x|,|y| <= 3 d; top two layers within 1 d
    assert len(back) == 11 * 11 * 2 and np.all(pos[back, 2] <= d + 1e-15)
    h = probes.probe_height(pos, front)
    assert h == pytest.approx(3.5 * d)
    attached = np.ones(len(pos), bool)
    flying = front[pos[front, 2] > 3.5 * d]
    pos2 = pos.copy()
    pos2[flying, 2] += 1e-3  # these flew off
    attached[flying] = False
    assert probes.probe_height(pos2, front, attached) == pytest.approx(3 * d)
    assert np.isnan(probes.probe_height(pos, front, np.zeros(len(pos), bool)))


def test_probes_ignore_a_sphere_knocked_off_the_tablet():
    # one sphere resting 2 d above the top face on the axis, not part of the tablet: without the
    # attached mask it is the whole top layer (the tablet's probes would be NaN once it is excluded)
    d = 1e-4
    g = np.arange(-5, 6) * d
    x, y, z = np.meshgrid(g, g, np.arange(5) * d, indexing="ij")
    pos = np.vstack([np.column_stack([x.ravel(), y.ravel(), z.ravel()]), [[0.0, 0.0, 6 * d]]])
    loose = len(pos) - 1
    front, _ = probes.select_probes(pos, d)
    assert list(front) == [loose]
    attached = np.ones(len(pos), bool)
    attached[loose] = False
    front, back = probes.select_probes(pos, d, attached=attached)
    assert loose not in front and len(front) == 7 * 7 * 2 and len(back) == 11 * 11 * 2
    assert probes.probe_height(pos, front, attached) == pytest.approx(3.5 * d)


def test_probe_displacement_does_not_jump_when_a_probe_reattaches():
    """Three probes at different heights, all risen by 2 um; the high one is off the tablet, then back on it."""
    z0 = np.array([10.0e-6, 40.0e-6, 90.0e-6])
    pos = np.zeros((4, 3))
    pos[:3, 2] = z0 + 2.0e-6
    pos[3, 2] = 5.0e-6  # not a probe
    attached = np.array([True, True, False, True])
    probe_idx = np.array([0, 1, 2])
    off = probes.probe_displacement(pos, probe_idx, z0, attached)
    on = probes.probe_displacement(pos, probe_idx, z0, np.ones(4, bool))
    assert off == pytest.approx(2.0e-6, rel=1e-12) and on == pytest.approx(2.0e-6, rel=1e-12)
    # the mean height, by contrast, jumps by 146/3 - 27 = 21.7 um: the spike this rule removes
    assert probes.probe_height(pos, probe_idx, np.ones(4, bool)) - probes.probe_height(
        pos, probe_idx, attached
    ) == pytest.approx(146.0e-6 / 3 - 27.0e-6, rel=1e-12)
    assert np.isnan(probes.probe_displacement(pos, probe_idx, z0, np.zeros(4, bool)))


def test_a_probe_that_left_the_tablet_stays_out():
    probe_idx = np.array([0, 1, 2])
    lost = np.zeros(3, bool)
    z0 = np.zeros(3)
    pos = np.zeros((4, 3))
    pos[:, 2] = [2.0e-6, 2.0e-6, 2.0e-6, 0.0]
    att = probes.still_attached(probe_idx, np.array([True, True, True, True]), lost)
    assert att.all() and not lost.any()
    att = probes.still_attached(probe_idx, np.array([True, True, False, True]), lost)  # probe 2 floats off ...
    assert list(lost) == [False, False, True] and not att[2]
    pos[2, 2] = 30.0e-6  # ... rises on its own and touches the tablet again
    att = probes.still_attached(probe_idx, np.array([True, True, True, True]), lost)
    assert not att[2] and att[3]  # still out; other particles untouched
    assert probes.probe_displacement(pos, probe_idx, z0, att) == pytest.approx(2.0e-6, rel=1e-12)


def test_centroid_height_unweighted_and_mass_weighted():
    pos = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 3.0], [0.0, 2.0, 5.0]])
    assert probes.centroid_z(pos) == pytest.approx(3.0)
    assert probes.centroid_z(pos, [1.0, 1.0, 2.0]) == pytest.approx((1.0 + 3.0 + 10.0) / 4.0)
