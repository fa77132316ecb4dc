"""Liquid fronts as the disintegration driver uses them: experimental power law or the chapter-6 model.

Both expose the same small interface so the driver does not care which one
runs: ``depth`` [m] at the current ``time`` [s], :meth:`time_for_advance`
(interval after which the front has moved by a given distance, used by the
quasi-static scheme's adaptive step) and :meth:`advance`.  The pore state
(``r_c``, ``eps``) is passed in; it is ignored by the power law.
"""

from __future__ import annotations

import math

from liquid.front import FrontIntegrator, PowerLaw
from liquid.permeability import capillary_pressure, carman_kozeny


class PowerLawFront:
    """``L = a t^b`` (Table 5.6); the pore state is not used."""

    kind = "power_law"

    def __init__(self, law: PowerLaw):
        self.law = law
        self.time = 0.0
        self.depth = 0.0
        self.pc = math.nan
        self.permeability = math.nan

    def depth_at(self, t: float) -> float:
        """Front depth [m] at time ``t`` [s]."""
        return float(self.law.depth(max(t, 0.0)))

    def time_for_advance(self, step: float, r_c=None, eps=None) -> float:
        """Interval [s] after which the front has advanced by ``step`` [m]."""
        return float(self.law.time_to_depth(self.depth + step)) - self.time

    def crossing_time(self, depth):
        """Time [s] at which the front reaches ``depth`` [m] (exact inverse)."""
        return self.law.time_to_depth(depth)

    def advance(self, dt: float, r_c=None, eps=None) -> float:
        self.time += dt
        self.depth = self.depth_at(self.time)
        return self.depth

    def state(self) -> dict:
        return {"time": self.time, "depth": self.depth}

    def restore(self, s: dict) -> None:
        self.time, self.depth = float(s["time"]), float(s["depth"])


class ModelFront:
    """Darcy / Carman-Kozeny front of Eq. 6.1-6.4 (:class:`liquid.front.FrontIntegrator`).

    Over an interval the capillary pressure and permeability of the pore state
    measured at its start are used (explicit, as the thesis's script), so
    ``L^2`` grows linearly within the interval: the crossing time of a depth
    between the old and the new front is exact for that interval.
    """

    kind = "model"

    def __init__(self, integrator: FrontIntegrator):
        self.integ = integrator
        self._t0 = 0.0
        self._l0 = 0.0

    @property
    def time(self) -> float:
        return self.integ.time

    @property
    def depth(self) -> float:
        return self.integ.depth

    @property
    def pc(self) -> float:
        return self.integ.pc

    @property
    def permeability(self) -> float:
        return self.integ.permeability

    def _rate(self, r_c, eps) -> float:
        """``d(L^2)/dt = 2 Pc K / (eps0 eta)`` [m^2/s] for the given pore state."""
        i = self.integ
        pc = capillary_pressure(r_c, i.surface_tension, i.contact_angle)
        k = carman_kozeny(i.r_p0, eps, i.z)
        return float(2.0 * pc * k / (i.eps0 * i.viscosity))

    def time_for_advance(self, step: float, r_c, eps) -> float:
        rate = self._rate(r_c, eps)
        if not rate > 0:
            return math.inf
        return ((self.depth + step) ** 2 - self.depth**2) / rate

    def advance(self, dt: float, r_c, eps) -> float:
        self._t0, self._l0 = self.time, self.depth
        return self.integ.step(dt, r_c, eps)

    def crossing_time(self, depth):
        """Time [s] at which the last interval's front passed ``depth`` [m] (``L^2`` linear in t)."""
        import numpy as np

        d = np.asarray(depth, float)
        l1, t1 = self.depth, self.time
        if l1 <= self._l0 or t1 <= self._t0:
            return np.full_like(d, t1)
        frac = (d**2 - self._l0**2) / (l1**2 - self._l0**2)
        return self._t0 + np.clip(frac, 0.0, 1.0) * (t1 - self._t0)

    def state(self) -> dict:
        return {**self.integ.state(), "t0": self._t0, "l0": self._l0}

    def restore(self, s: dict) -> None:
        self.integ.restore(s)
        self._t0, self._l0 = float(s["t0"]), float(s["l0"])
