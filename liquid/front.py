"""Liquid-front models: how deep the liquid has penetrated the tablet, ``L(t)``.

* :func:`washburn` - Washburn's capillary rise in a rigid tube (Eq. 1.1).
* :func:`schuchard_berg` - Washburn with a linearly constricting pore radius (Eq. 1.9).
* :func:`cai_yu` - Washburn with tortuosity (Eq. 1.10).
* :class:`PowerLaw` - the experimental fits ``L = a t^b`` (Table 5.6).
* :class:`FrontIntegrator` - the chapter-6 Darcy model with a modified
  Carman-Kozeny permeability (Eq. 6.1-6.4), advanced step by step with the
  pore radius ahead of the front ``r_c(t)`` and the wetted porosity ``eps(t)``
  measured on the evolving packing.

SI throughout: lengths [m], times [s], surface tension [N/m], viscosity [Pa s],
contact angle [rad], pressures [Pa], permeabilities [m^2].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .permeability import capillary_pressure, carman_kozeny


def washburn(t, r_c, surface_tension, contact_angle, viscosity):
    """Washburn penetration depth ``L = sqrt(gamma cos(theta) r_c t / (2 eta))`` (Eq. 1.1).

    Parameters
    ----------
    t : array_like
        Time [s].
    r_c : float
        Capillary radius [m].
    surface_tension : float
        ``gamma`` [N/m].
    contact_angle : float
        ``theta`` [rad].
    viscosity : float
        ``eta`` [Pa s].

    Returns
    -------
    ndarray
        ``L`` [m].
    """
    t = np.asarray(t, float)
    return np.sqrt(surface_tension * np.cos(contact_angle) * r_c * t / (2.0 * viscosity))


def schuchard_berg(t, r_c0, constriction_rate, surface_tension, contact_angle, viscosity):
    """Front in a swelling medium with ``r_h = r_c0 - a_c t`` (Schuchard and Berg, Eq. 1.9).

    ``L^2 = r_c0 gamma cos(theta) / (2 eta) * (t - a_c t^2 / r_c0 + a_c^2 t^3 / (3 r_c0^2))``.
    The bracket equals ``integral_0^t (r_h / r_c0)^2 dt'``, so the model is
    Washburn with a pore radius closing linearly; it is only meaningful until
    the pores close, ``t < r_c0 / a_c``, after which ``L`` stays constant
    (this function holds it there).

    Parameters
    ----------
    t : array_like
        Time [s].
    r_c0 : float
        Initial capillary radius [m].
    constriction_rate : float
        ``a_c`` [m/s], >= 0.
    surface_tension, contact_angle, viscosity : float
        ``gamma`` [N/m], ``theta`` [rad], ``eta`` [Pa s].

    Returns
    -------
    ndarray
        ``L`` [m].
    """
    t = np.asarray(t, float)
    if constriction_rate > 0:
        t = np.minimum(t, r_c0 / constriction_rate)
    k = constriction_rate / r_c0
    bracket = t - k * t**2 + k**2 * t**3 / 3.0
    return np.sqrt(r_c0 * surface_tension * np.cos(contact_angle) / (2.0 * viscosity) * bracket)


def cai_yu(t, r_c0, tortuosity, surface_tension, contact_angle, viscosity):
    """Washburn front corrected for tortuosity ``tau = L_f / L`` (Cai and Yu 2011, Eq. 1.10).

    The liquid travels ``L_f = tau L`` along the tortuous path at Washburn's
    rate, so the straight-line depth is ``L = washburn(t) / tau``.  (The
    thesis prints Eq. 1.10 with ``1/(2 tau)`` in front of the square root and
    without ``t``; as printed it is not a length.  We use the form that
    reduces to Eq. 1.1 for a straight capillary, ``tau = 1``.)

    Parameters
    ----------
    t : array_like
        Time [s].
    r_c0 : float
        Capillary radius [m].
    tortuosity : float
        ``tau`` [-], >= 1.
    surface_tension, contact_angle, viscosity : float
        ``gamma`` [N/m], ``theta`` [rad], ``eta`` [Pa s].

    Returns
    -------
    ndarray
        ``L`` [m].
    """
    if tortuosity < 1.0:
        raise ValueError(f"tortuosity must be >= 1, got {tortuosity!r}")
    return washburn(t, r_c0, surface_tension, contact_angle, viscosity) / tortuosity


@dataclass(frozen=True)
class PowerLaw:
    """Experimental liquid-penetration fit ``L = a t^b`` (Table 5.6).

    Parameters
    ----------
    a : float
        Prefactor [m s^-b] (SI; Table 5.6 prints it in mm, see :meth:`from_mm`).
    b : float
        Exponent [-].
    """

    a: float
    b: float

    def __post_init__(self):
        if not (self.a > 0 and self.b > 0):
            raise ValueError(f"power law needs a > 0 and b > 0, got a={self.a!r}, b={self.b!r}")

    @classmethod
    def from_mm(cls, a_mm, b):
        """Build from the thesis's units: ``L`` [mm] ``= a_mm t[s]^b`` (Table 5.6)."""
        return cls(a=a_mm * 1e-3, b=b)

    def depth(self, t):
        """Penetration depth [m] at time ``t`` [s] (``t < 0`` -> 0)."""
        t = np.maximum(np.asarray(t, float), 0.0)
        return self.a * t**self.b

    def time_to_depth(self, depth):
        """Time [s] at which the front reaches ``depth`` [m] (inverse of :meth:`depth`)."""
        return (np.asarray(depth, float) / self.a) ** (1.0 / self.b)


class FrontIntegrator:
    """Incremental integrator of the chapter-6 liquid front (Eq. 6.1-6.4).

    ``L(t) = sqrt(2 Pc(t) / (eps0 eta) * sum_i K(t_i) dt_i)`` with
    ``Pc = gamma cos(theta) / r_c(t)`` (Eq. 6.2) and ``K`` the modified
    Carman-Kozeny permeability of the wetted porosity ``eps(t)`` (Eq. 6.3).
    Each :meth:`step` takes the interval and the pore state measured on the
    packing for that interval; the integral is the rectangle sum of Eq. 6.4
    (``K`` of the interval times its length), and the capillary pressure is
    that of the current ``r_c``, as in the thesis.

    Parameters
    ----------
    eps0 : float
        Initial tablet porosity [-], in (0, 1).
    r_p0 : float
        Initial (mean) particle radius [m].
    z : float
        Carman-Kozeny correction factor [-] (Table 6.4 or the regressions of
        :mod:`liquid.regressions`).
    surface_tension, contact_angle, viscosity : float
        ``gamma`` [N/m], ``theta`` [rad], ``eta`` [Pa s] (Table 6.1).
    """

    def __init__(self, eps0, r_p0, z, surface_tension, contact_angle, viscosity):
        if not 0.0 < eps0 < 1.0:
            raise ValueError(f"eps0 must lie in (0, 1), got {eps0!r}")
        for name, v in (("r_p0", r_p0), ("z", z), ("surface_tension", surface_tension), ("viscosity", viscosity)):
            if not v > 0:
                raise ValueError(f"{name} must be > 0, got {v!r}")
        self.eps0 = float(eps0)
        self.r_p0 = float(r_p0)
        self.z = float(z)
        self.surface_tension = float(surface_tension)
        self.contact_angle = float(contact_angle)
        self.viscosity = float(viscosity)
        self.time = 0.0
        self.k_integral = 0.0
        self.depth = 0.0
        self.pc = float("nan")
        self.permeability = float("nan")

    def state(self) -> dict:
        """Checkpointable state (all floats)."""
        return {"time": self.time, "k_integral": self.k_integral, "depth": self.depth}

    def restore(self, state: dict) -> None:
        """Restore a :meth:`state` taken earlier."""
        self.time = float(state["time"])
        self.k_integral = float(state["k_integral"])
        self.depth = float(state["depth"])

    def step(self, dt, r_c, eps):
        """Advance by ``dt`` [s] with pore radius ``r_c`` [m] and wetted porosity ``eps`` [-].

        Returns
        -------
        float
            The new front depth ``L`` [m].
        """
        if dt < 0:
            raise ValueError(f"dt must be >= 0, got {dt!r}")
        self.pc = float(capillary_pressure(r_c, self.surface_tension, self.contact_angle))
        self.permeability = float(carman_kozeny(self.r_p0, eps, self.z))
        self.k_integral += self.permeability * dt
        self.time += dt
        self.depth = float(np.sqrt(2.0 * self.pc / (self.eps0 * self.viscosity) * self.k_integral))
        return self.depth

    def closed_form(self, t, r_c, eps):
        """``L(t)`` for constant ``r_c`` and ``eps``: ``sqrt(2 Pc K t / (eps0 eta))`` [m]."""
        pc = capillary_pressure(r_c, self.surface_tension, self.contact_angle)
        k = carman_kozeny(self.r_p0, eps, self.z)
        return np.sqrt(2.0 * pc * k * np.asarray(t, float) / (self.eps0 * self.viscosity))
