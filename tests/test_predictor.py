"""The relaxation's linear predictor (disintegration/predictor.py): one solve balances a linear spring network."""

import numpy as np
import pytest

from disintegration import predictor as pr


def test_the_tangent_follows_the_luding_branch():
    k1, k2, kc = 1.0e4, 5.0e4, 1.0e3
    # loading branch (virgin overlap: delta_null 0 -> k2 delta > k1 delta), elastic branch, adhesive limit
    d0 = np.array([0.0, 0.9e-6, 1.2e-6])
    delta = np.array([1.0e-6, 1.0e-6, 1.0e-6])
    k = pr.luding_tangent_stiffness(k1, k2, kc, d0, delta)
    # k2 (delta - d0): 0.05 >= k1 delta = 0.01: loading; 0.005 in (-kc delta, k1 delta): elastic; -0.01 < -0.001
    assert k.tolist() == [k1, k2, 0.0]


def _spring_forces(x, r, pairs, k):
    """Net force on each sphere of a linear normal-spring network (repulsive where the spheres overlap)."""
    f = np.zeros_like(x)
    for (i, j), kk in zip(pairs, k):
        d = x[j] - x[i]
        dist = np.linalg.norm(d)
        over = r[i] + r[j] - dist
        f[i] -= kk * over * d / dist
        f[j] += kk * over * d / dist
    return f


def test_two_grown_spheres_are_moved_apart_until_their_spring_is_unloaded():
    r = np.array([1.0e-4, 1.0e-4])
    x = np.array([[0.0, 0.0, 0.0], [1.98e-4, 0.0, 0.0]])  # 2 um overlap
    pairs, k = np.array([[0, 1]]), np.array([1.0e4])
    f = _spring_forces(x, r, pairs, k)
    u = pr.equilibrium_displacement(x, pairs, k, f, r, shift=1e-9)
    assert u[0] == pytest.approx([-1.0e-6, 0.0, 0.0], abs=1e-12)
    assert u[1] == pytest.approx([1.0e-6, 0.0, 0.0], abs=1e-12)


def test_a_small_overlapping_cluster_is_balanced_far_better_than_it_started():
    rng = np.random.default_rng(1)
    # a 3 x 3 x 3 lattice of touching spheres, then every sphere grown by 1 %
    r0 = 1.0e-4
    g = np.arange(3) * 2 * r0
    x = np.array([(a, b, c) for a in g for b in g for c in g]) + rng.normal(0.0, 1e-7, (27, 3))
    r = np.full(27, 1.01 * r0) * (1 + rng.uniform(0.0, 0.005, 27))
    d = np.linalg.norm(x[:, None] - x[None, :], axis=2)
    pairs = np.array([(i, j) for i in range(27) for j in range(i + 1, 27) if d[i, j] < r[i] + r[j]])
    k = np.full(len(pairs), 1.0e4)
    f = _spring_forces(x, r, pairs, k)
    u = pr.equilibrium_displacement(x, pairs, k, f, r, shift=1e-6, max_step=1.0)
    after = _spring_forces(x + u, r, pairs, k)
    # linear in the displacements up to the normals' rotation: what is left is second order
    assert np.linalg.norm(after) < 0.02 * np.linalg.norm(f)


def test_no_force_no_move_and_every_move_is_capped():
    x = np.array([[0.0, 0.0, 0.0], [2.0e-4, 0.0, 0.0]])
    r = np.array([1.0e-4, 1.0e-4])
    pairs, k = np.array([[0, 1]]), np.array([1.0e4])
    assert not pr.equilibrium_displacement(x, pairs, k, np.zeros((2, 3)), r).any()
    # a force across the normal: a mechanism of normal springs, held only by the shift, so capped
    f = np.array([[0.0, 1.0e-3, 0.0], [0.0, -1.0e-3, 0.0]])
    u = pr.equilibrium_displacement(x, pairs, k, f, r, shift=1e-6, max_step=0.05)
    assert np.linalg.norm(u, axis=1) == pytest.approx([5e-6, 5e-6])


def test_tangential_springs_balance_a_shear_force_that_normal_springs_alone_cannot():
    x = np.array([[0.0, 0.0, 0.0], [2.0e-4, 0.0, 0.0]])
    r = np.array([1.0e-4, 1.0e-4])
    pairs, k, ks = np.array([[0, 1]]), np.array([1.0e4]), np.array([5.0e3])
    f = np.array([[0.0, 1.0e-3, 0.0], [0.0, -1.0e-3, 0.0]])  # opposite shear forces across the contact
    u = pr.equilibrium_displacement(x, pairs, k, f, r, shift=1e-9, max_step=1.0, shear_stiffness=ks)
    # the tangential spring takes it: relative slip 1e-3 / 5e3 = 2e-7 m, shared between the two
    assert u[0] == pytest.approx([0.0, 1.0e-7, 0.0], abs=1e-13)
    assert u[1] == pytest.approx([0.0, -1.0e-7, 0.0], abs=1e-13)
