"""Per-particle swelling bookkeeping and the quasi-static macro step (pure numpy).

:class:`ParticleSwelling` holds what the DEM driver needs between updates:
dry radii, when each particle was wetted, its available-surface fraction
``f_w`` and accumulated dimensionless time ``tau = sum f_w D dt / r0^2``;
radii follow the exact solution of Eq. 5.4-5.5 (:mod:`swelling.model`), so an
update of any length is exact for constant ``f_w``.

:func:`choose_interval` picks the physical length of the next quasi-static
macro step; :class:`StopRule` decides when the swelling maximum has passed.
"""

from __future__ import annotations

import math

import numpy as np

from measures.curves import MAX_REL_TOL, time_of_max
from swelling.model import curve_for, growth_rate, radius_by_material


class ParticleSwelling:
    """Swelling state of all particles of a tablet.

    Parameters
    ----------
    r0 : (N,) array_like
        Dry radii [m].
    material_index : (N,) array_like of int
        Index into ``materials``.
    materials : sequence of (D, q_max, rho_s)
        Diffusion coefficient [m^2/s], maximum absorption ratio [-] and true
        density [kg/m^3] of each material (Table 5.1 / 4.2).
    rho_w : float
        Liquid density [kg/m^3].
    """

    def __init__(self, r0, material_index, materials, rho_w):
        self.r0 = np.asarray(r0, float).copy()
        self.material_index = np.asarray(material_index, dtype=np.int64).copy()
        self.materials = [tuple(float(v) for v in m) for m in materials]
        self.rho_w = float(rho_w)
        self.curves = [curve_for(q, rho, self.rho_w) for (_, q, rho) in self.materials]
        mat = np.array(self.materials).reshape(-1, 3)
        self.D = mat[self.material_index, 0]
        self.q_max = mat[self.material_index, 1]
        self.rho_s = mat[self.material_index, 2]
        n = self.r0.size
        self.tau = np.zeros(n)
        self.swell_start = np.full(n, np.nan)
        self.f_w = np.ones(n)

    @property
    def wet(self) -> np.ndarray:
        """Mask of wetted particles."""
        return np.isfinite(self.swell_start)

    def wet_particles(self, mask, start_times) -> int:
        """Mark dry particles in ``mask`` as wetted at ``start_times`` [s]; returns how many."""
        new = np.asarray(mask, bool) & ~self.wet
        self.swell_start[new] = np.broadcast_to(np.asarray(start_times, float), self.r0.shape)[new]
        return int(new.sum())

    def advance(self, t_old: float, t_new: float) -> None:
        """Accumulate ``tau`` over ``[t_old, t_new]`` for wetted particles (each from its own start)."""
        w = self.wet
        start = np.maximum(np.where(w, self.swell_start, t_new), t_old)
        span = np.maximum(t_new - start, 0.0)
        self.tau = self.tau + self.f_w * self.D * span / self.r0**2

    def radii(self) -> np.ndarray:
        """Current radii [m] (Eq. 5.4-5.5, exact)."""
        return radius_by_material(self.tau, self.r0, self.material_index, self.curves)

    def relative_rate(self, mask=None, at_onset=False) -> np.ndarray:
        """``(dr/dt) / r0`` [1/s] of the particles in ``mask`` (Eq. 5.4); at their dry size if ``at_onset``."""
        sel = np.ones(self.r0.size, bool) if mask is None else np.asarray(mask, bool)
        r0 = self.r0[sel]
        r = r0 if at_onset else self.radii()[sel]
        rate = growth_rate(r, r0, self.D[sel], self.q_max[sel], self.rho_s[sel], self.rho_w, self.f_w[sel])
        return np.maximum(rate, 0.0) / r0

    def state(self) -> dict:
        return {"tau": self.tau.copy(), "swell_start": self.swell_start.copy(), "f_w": self.f_w.copy()}

    def restore(self, s: dict) -> None:
        self.tau = np.asarray(s["tau"], float).copy()
        self.swell_start = np.asarray(s["swell_start"], float).copy()
        self.f_w = np.asarray(s["f_w"], float).copy()


def choose_interval(
    front,
    swelling: ParticleSwelling,
    depth_of_particles,
    *,
    radius_step,
    front_step,
    dt_max,
    dt_min,
    pore=(None, None),
    until=math.inf,
):
    """Physical length [s] of the next quasi-static macro step.

    The step is the largest that keeps (i) the front advance below
    ``front_step`` [m], (ii) the relative radius change of every wetted
    particle, and of every dry one the front can reach in the step (at its
    onset rate, the fastest), below its ``radius_step``, (iii) the step below
    ``dt_max``; it is at least ``dt_min`` and never passes ``until`` (an end
    time or snapshot time).

    Parameters
    ----------
    front : PowerLawFront or ModelFront
    swelling : ParticleSwelling
    depth_of_particles : (N,) array_like
        Depth of each particle centre below the reference surface [m].
    radius_step : float or (N,) array_like
        Bound of the relative radius change per step [-], one for all particles or one each.
    front_step, dt_max, dt_min : float
    pore : (r_c, eps)
        Pore state for the model front.
    until : float
        Absolute time [s] the step must not pass.

    Returns
    -------
    float
    """
    dt = float(dt_max)
    dt = min(dt, front.time_for_advance(front_step, *pore))
    wet = swelling.wet
    step = np.broadcast_to(np.asarray(radius_step, float), wet.shape)
    reach = (~wet) & (np.asarray(depth_of_particles, float) <= front.depth + front_step)
    for sel, onset in ((wet, False), (reach, True)):
        if np.any(sel):
            rate = swelling.relative_rate(sel, at_onset=onset)
            fast = rate > 0
            if np.any(fast):
                dt = min(dt, float(np.min(step[sel][fast] / rate[fast])))
    dt = max(dt, dt_min)
    if until > front.time:
        dt = min(dt, until - front.time)
    return float(dt)


def relaxation_converged(unbalanced, residual_mean_N, tol, force_floor_N):
    """Has a quasi-static relaxation converged?

    YADE's unbalanced force is the mean resultant force on a particle divided
    by the mean contact force.  While a swelling tablet loosens its contact
    forces fall by orders of magnitude (to 1e-4 of the compact's in the PH101
    + CCS validation runs), and the same ratio then asks for ever smaller
    absolute residuals: relaxations ran into their step cap while the swelling
    changed by 0.01 um per update.  So the residual is judged against the
    larger of the mean contact force and a fixed floor: converged when
    ``unbalanced < tol`` or ``residual_mean_N < tol * force_floor_N``.

    Parameters
    ----------
    unbalanced : float
        YADE's ``unbalancedForce()`` [-].
    residual_mean_N : float or None
        Mean magnitude of the resultant force on the particles [N]; only
        needed (and may be None) when ``unbalanced >= tol``.
    tol : float
        Relaxation tolerance ``relax_tol`` [-].
    force_floor_N : float
        Floor of the force scale [N] (``relax_force_floor`` times the mean
        contact force of the compact at t = 0); 0 disables it.

    Returns
    -------
    bool
    """
    if unbalanced < tol:
        return True
    return force_floor_N > 0 and residual_mean_N is not None and residual_mean_N < tol * force_floor_N


class StopRule:
    """When has the swelling maximum passed?

    The time of the maximum ``t_max`` is the first time the swelling comes
    within ``rel_tol`` of its running maximum (:func:`measures.curves.time_of_max`);
    the run stops once the liquid has reached every particle (``front_done``:
    while the front is still inside the tablet a dip of the swelling is noise or
    local break-up, not the maximum) and ``t >= max((1 + hold) t_max, t_max + min_hold)``.
    ``min_hold`` keeps a thin tablet, whose front is through in a fraction of a
    second, from stopping at a transient dip while its particles still have most
    of their swelling ahead (the driver passes one particle swelling time).

    Parameters
    ----------
    hold : float
        Waiting time after the maximum, relative to ``t_max`` [-].
    rel_tol : float
        Relative tolerance of the maximum [-].
    min_hold : float
        Waiting time after the maximum at least [s].
    """

    def __init__(self, hold=0.5, rel_tol=MAX_REL_TOL, min_hold=0.0):
        self.hold = float(hold)
        self.rel_tol = float(rel_tol)
        self.min_hold = float(min_hold)
        self.t: list[float] = []
        self.s: list[float] = []

    def update(self, t: float, swelling: float, front_done: bool = True) -> bool:
        """Record a point; True if the run can stop."""
        self.t.append(float(t))
        self.s.append(float(swelling) if math.isfinite(swelling) else 0.0)
        if len(self.t) < 3 or max(self.s) <= 0 or not front_done:
            return False
        t_max = self.t_max
        return t >= max((1.0 + self.hold) * t_max, t_max + self.min_hold) and t_max > 0

    @property
    def t_max(self) -> float:
        return time_of_max(np.array(self.t), np.array(self.s), self.rel_tol) if self.t else math.nan


def expected_end_s(end_time: float, t_bottom: float, swell_time: float, rule: StopRule | None) -> float:
    """Physical time [s] a run's progress line counts to.

    Without a stop rule (``stop = "end_time"``): ``end_time``.  With one: the later of two estimates, at most
    ``end_time``.  The first is known from the start: the front's arrival at the bottom (``t_bottom`` [s]) plus
    one particle swelling time (``swell_time`` [s]), waited on by the rule's ``hold``; ``end_time`` while the
    arrival is unknown.  The second is the earliest the rule can stop on the series so far,
    ``max((1 + hold) t_max, t_max + min_hold)`` for its running maximum, which moves on while the swelling
    keeps rising.  Without it a run whose maximum comes long after the first estimate (the thesis's real-time
    scheme on a thin tablet: the front through in a second, the maximum at 35 s) read 99 % done, ETA 0,
    for most of its length.
    """
    if rule is None:
        return end_time
    first = (1.0 + rule.hold) * (t_bottom + swell_time) if math.isfinite(t_bottom) else end_time
    t_max = rule.t_max
    earliest = max((1.0 + rule.hold) * t_max, t_max + rule.min_hold) if math.isfinite(t_max) else 0.0
    return min(end_time, max(first, earliest))


def disintegration_end_s(t, largest, below: float, end_time: float) -> float:
    """Physical time [s] a ``stop = "disintegrated"`` run's progress line counts to.

    ``end_time`` until the largest fragment's mass fraction (``largest`` at times ``t``, the recent points)
    has fallen over them; then the time at which that recent fall, continued in a straight line, reaches
    ``below``, at most ``end_time``.  Counting to ``end_time`` throughout made the ETA of the break-up study's
    runs (90 s, most disintegrated between 8 and 71 s) 22 times the time left at a quarter of the way (median,
    ``make bench-eta``).
    """
    t = np.asarray(t, float)
    f = np.asarray(largest, float)
    ok = np.isfinite(t) & np.isfinite(f)
    t, f = t[ok], f[ok]
    if t.size < 2 or not f[-1] < f[0] or not t[-1] > t[0]:
        return end_time
    rate = (f[0] - f[-1]) / (t[-1] - t[0])  # fall per second [1/s]
    return min(end_time, float(t[-1]) + max(float(f[-1]) - below, 0.0) / rate)


def remaining_wall_s(
    t_now: float,
    t_end: float,
    longest_step: float,
    wall_per_update: float,
    short_until: float = math.nan,
    recent_step: float = math.nan,
) -> float:
    """Wall time [s] still to go: the macro steps left to ``t_end``, each costing the recent wall time per update.

    While the front is still wetting particles (``t_now`` before ``short_until``, when it will have wetted them
    all [s]: the driver's ``_t_through``, at the bottom of the tablet as swollen so far), the steps are bounded
    by its advance and by the freshly wetted particles' onset, so they stay about as long as the recent ones
    (``recent_step`` [s], their mean over the same window); from then on they are counted at their longest
    (``longest_step``, ``dt_max``).  Without that time (or a recent step) every step left counts at its longest,
    which is a lower bound on their number.

    History: counting every step at its longest was chosen on the two finished runs on the machine at the time
    (the 400-sphere demo, a 170-sphere model-front run: 0.8-2.1x the true remaining time at 5-90 % of the run,
    against 3.3-6.4x for the extrapolation since the start).  On the reduced-scale validation runs with CCS (the
    fast-swelling disintegrant keeps the steps at a tenth of ``dt_max`` while the front wets it) it gave 0.12-0.65x
    the time left at 10 to 75 % of their wall time; with the short phase, 0.44-1.05x (replayed on the nine
    finished runs of the calibrated validation, ``make bench-eta``; the short phase and its end were chosen
    after looking at them, ``docs/decisions.md``).

    Parameters
    ----------
    t_now, t_end : float
        Physical time now and where the progress line counts to [s].
    longest_step : float
        Longest macro step [s].
    wall_per_update : float
        Recent wall time per update [s].
    short_until : float, optional
        Physical time up to which the steps stay as long as the recent ones [s] (NaN: none).
    recent_step : float, optional
        Mean physical length of the recent steps [s] (NaN: unknown).

    Returns
    -------
    float
        Wall time [s], 0 when nothing is left or an input is not usable.
    """
    if not (t_end > t_now and longest_step > 0 and wall_per_update >= 0):
        return 0.0
    steps = (t_end - t_now) / longest_step
    if t_now < short_until and 0 < recent_step < longest_step:
        t_mid = min(short_until, t_end)
        steps = (t_mid - t_now) / recent_step + (t_end - t_mid) / longest_step
    return steps * wall_per_update


def replay_stop(t, swelling, front_done, rule: StopRule) -> int | None:
    """Where ``rule`` would have stopped a finished run: the index of the first row at which
    :meth:`StopRule.update` says stop, or ``None`` if it never does.

    Parameters
    ----------
    t, swelling : sequence of float
        The run's time series [s], [m] (:func:`stop_measure_series`).
    front_done : sequence of bool
        Whether the front was through at each row.
    rule : StopRule
        A fresh rule (it records the points).
    """
    for k, (tk, sk, done) in enumerate(zip(t, swelling, front_done)):
        if rule.update(tk, sk, bool(done)):
            return k
    return None


MEASURE_COLUMNS = {"front_face": "swelling_m", "thickness": "thickness_swelling_m", "holder": "holder_signal_m"}
"""Time-series column of each swelling measure a run can stop on (``stop_measure``) [m]."""

MEASURE_NAMES = {
    "front_face": "front-face swelling",
    "thickness": "two-face thickness",
    "holder": "signal of the face opposite the holder",
}
"""How logs and reports name each measure."""


def stop_measure_series(rows, measure: str) -> tuple[list[float], list[float]]:
    """Times [s] and swelling [m] the stop rule follows, from a run's time-series rows.

    ``measure`` is ``"front_face"`` (column ``swelling_m``), ``"holder"``
    (``holder_signal_m``) or ``"thickness"``
    (``thickness_swelling_m``; rows written before that column existed get it
    from ``front_probe_z_m - back_probe_z_m`` relative to the first row, as
    :func:`measures.curves.thickness_swelling`).  A missing or non-finite value
    counts as 0, as :meth:`StopRule.update` records it.

    Parameters
    ----------
    rows : list of dict
        Time-series rows, oldest first.
    measure : str

    Returns
    -------
    (list of float, list of float)
    """
    if measure not in MEASURE_COLUMNS:
        raise ValueError(f"stop measure {measure!r}; allowed: {', '.join(map(repr, MEASURE_COLUMNS))}")
    t, s = [], []
    ref = None
    for row in rows:
        if measure != "thickness":
            v = row.get(MEASURE_COLUMNS[measure], math.nan)
        else:
            v = row.get("thickness_swelling_m", math.nan)
            if not _finite(v):
                gap = float(row.get("front_probe_z_m", math.nan)) - float(row.get("back_probe_z_m", math.nan))
                if ref is None and math.isfinite(gap):
                    ref = gap
                v = gap - ref if ref is not None and math.isfinite(gap) else math.nan
        t.append(float(row["time_s"]))
        s.append(float(v) if _finite(v) else 0.0)
    return t, s


def _finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False
