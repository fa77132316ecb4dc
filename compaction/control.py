"""Control quantities of a quasi-static compaction: time step, inertial number, pressures, porosity.

Pressure conventions
--------------------
The thesis script stops loading when *each* punch carries ``comp_press * A``
and records ``(F_upper + F_lower) / A``; Table 5.3's sigma is therefore the sum
of both punch pressures (its default ``comp_press`` of 79.2 MPa goes with
sigma = 162 MPa).  ``"sum"`` (default, to reproduce the thesis): loading stops
when both punches carry ``sigma A / 2``; ``"punch"``: when both carry ``sigma A``.
"""

from __future__ import annotations

import math

import numpy as np

CONVENTIONS = ("sum", "punch")


def critical_timestep(m_min: float, k_max: float) -> float:
    """``sqrt(m_min / k_max)`` [s]: the oscillation time scale of the stiffest, lightest contact.

    With the Luding law the stiffest branch is the unloading stiffness ``kp``;
    YADE's ``PWaveTimeStep`` does not know Luding (``kn`` is never set), so
    the time step is set from this with a safety factor.
    """
    if not (m_min > 0 and k_max > 0):
        raise ValueError(f"m_min and k_max must be > 0, got {m_min!r}, {k_max!r}")
    return math.sqrt(m_min / k_max)


def inertial_number(strain_rate: float, diameter: float, density: float, pressure: float) -> float:
    """``I = gamma_dot d sqrt(rho / P)`` [-]; quasi-static for ``I`` well below 1e-2.

    Parameters
    ----------
    strain_rate : float
        Axial strain rate ``(v_upper + v_lower) / H`` [1/s].
    diameter : float
        Mean particle diameter [m].
    density : float
        Particle density used in the dynamics (after density scaling) [kg/m^3].
    pressure : float
        Confining (mean punch) pressure [Pa], > 0.
    """
    if pressure <= 0:
        return math.inf
    return abs(strain_rate) * diameter * math.sqrt(density / pressure)


def target_punch_force(sigma: float, area: float, convention: str) -> float:
    """Force [N] each punch must carry to reach ``sigma`` [Pa] under ``convention``."""
    if convention not in CONVENTIONS:
        raise ValueError(f"pressure_convention must be one of {CONVENTIONS}, got {convention!r}")
    return sigma * area / (2.0 if convention == "sum" else 1.0)


def reported_pressure(f_upper: float, f_lower: float, area: float, convention: str) -> float:
    """Compaction pressure [Pa] as the convention reports it: sum of both punches, or their mean."""
    if convention not in CONVENTIONS:
        raise ValueError(f"pressure_convention must be one of {CONVENTIONS}, got {convention!r}")
    total = (abs(f_upper) + abs(f_lower)) / area
    return total if convention == "sum" else total / 2.0


def cylinder_porosity(solid_volume: float, radius: float, height: float) -> float:
    """``1 - V_solid / (pi R^2 H)`` [-]: the tablet's volume porosity (what experiments measure)."""
    if height <= 0:
        return math.nan
    return 1.0 - solid_volume / (math.pi * radius**2 * height)


def luding_knee_overlap(phi_f: float, k1: float, kp: float, r1, r2):
    """Overlap [m] at which a Luding contact leaves its plastic branch, ``kp/(kp - k1) PhiF 2 r1 r2/(r1 + r2)``.

    Beyond it the contact is loaded along the elastic limit branch ``kp (delta - PhiF a12)``, ``kp/k1``
    times stiffer (YADE's ``Ip2_LudingMat_LudingMat_LudingPhys``; Luding 2008, Eq. 7).  Vectorised.
    """
    r1, r2 = np.asarray(r1, float), np.asarray(r2, float)
    return kp / (kp - k1) * phi_f * 2.0 * r1 * r2 / (r1 + r2)


def mean_overlap_over_radius(pairs, overlaps, radii) -> float:
    """Mean over contacts of overlap / reduced radius ``a12 = 2 r1 r2 / (r1 + r2)`` [-] (nan without contacts).

    The reduced radius is the Luding law's length scale (``DeltPNull = PhiF a12``), so this is the
    number to compare with ``PhiF``.

    Parameters
    ----------
    pairs : (M, 2) int array
        Indices into ``radii`` of each contact's spheres.
    overlaps : (M,) array
        Penetration depths [m].
    radii : (N,) array
        Sphere radii [m].
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if not len(pairs):
        return math.nan
    r1, r2 = np.asarray(radii, float)[pairs[:, 0]], np.asarray(radii, float)[pairs[:, 1]]
    return float(np.mean(np.asarray(overlaps, float) / (2.0 * r1 * r2 / (r1 + r2))))


def translational_kinetic_energy(masses, velocities) -> float:
    """Kinetic energy [J] of the centre-of-mass translation of a set of bodies, ``|sum m v|^2 / (2 sum m)``.

    Subtracted from the total it leaves the energy of the motion relative to the centre of mass
    (König's theorem): what a free tablet's relaxation has to damp, a rigid drift excluded.
    """
    m = np.asarray(masses, float)
    p = (m[:, None] * np.asarray(velocities, float).reshape(-1, 3)).sum(axis=0)
    return float(p @ p / (2.0 * m.sum())) if m.sum() > 0 else 0.0


RATTLER_SHARE = 0.01
"""Share of the fastest spheres :func:`bulk_kinetic_energy` leaves out (loose surface spheres, rattlers)."""


def bulk_kinetic_energy(masses, velocities, rattler_share: float = RATTLER_SHARE) -> float:
    """Translational kinetic energy [J] of a tablet's bulk motion: relative to its centre of mass,
    without its fastest spheres.

    A free tablet's relaxation has to damp its internal motion (e.g. radial breathing).  Two kinds of
    motion that local damping does not slow are left out: the rigid translation of the whole tablet
    (no net force acts on it) and the ``ceil(rattler_share N)`` fastest spheres relative to it, loose
    surface spheres that roll on their neighbours (the Luding law has no rolling resistance).
    """
    m = np.asarray(masses, float)
    v = np.asarray(velocities, float).reshape(-1, 3)
    if not len(m) or m.sum() <= 0:
        return 0.0
    rel = v - (m[:, None] * v).sum(axis=0) / m.sum()
    ke = 0.5 * m * (rel**2).sum(axis=1)
    n_out = min(len(m) - 1, math.ceil(rattler_share * len(m)))
    return float(np.sort(ke)[: len(m) - n_out].sum())
