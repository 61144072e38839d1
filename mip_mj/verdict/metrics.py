"""Time-response metrics of an episode, with their definitions stated.

- **settling time** ``t_s``: time from the event until the signal last leaves a band
  around its final target and stays inside for good. The band is 2 % of the step size
  (position step), or 2 % of the peak deviation after the event (returning to a set
  point: pendulum angle, position after a disturbance), never narrower than a floor
  (1 mm for position, 0.05° for the pendulum angle).
- **rise time** ``t_r``: 10 % → 90 % of the way from the value at the event to the target
  (position step) or to the first peak of the deviation (pendulum).
- **overshoot** ``M_p``: peak beyond the target as a percentage of the step size.
- **deviation**: the pendulum angle's minimum and maximum, degrees.
- **effort**: ∫ (T1² + T2²) dt in N²·m²·s; **peak torque**: max |T_i| in N·m.
- **chattering** (torque activity): total variation of the applied torques per second,
  Σ|ΔT_i| / (t_end − t0), N·m/s: ≈ 0.5 for the nominal robot rejecting the 1 N·m pulse. It
  counts activity of any kind (sensor noise, a transient in a short window), so limit cycles
  are judged by :mod:`mip_mj.verdict.oscillation`, not by it.

Every metric is measured on the window from the event ``t0`` to the end, except the ones in
:data:`WHOLE_EPISODE` (``max_abs_phi_deg``: the safety bound, never exceeded, from t = 0).
A signal that never settles reports ``None`` (it still counts as unsettled for criteria).
"""

from __future__ import annotations

import math

import numpy as np

POSITION_FLOOR = 1e-3  # m
PHI_FLOOR = math.radians(0.05)  # rad
BAND = 0.02

#: The metrics measured over the whole episode (t = 0 to the end); all others from the event.
WHOLE_EPISODE = frozenset({"max_abs_phi_deg"})


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float, t0: float = 0.0) -> float | None:
    """When a signal enters a band around its target for good.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times, s, ascending.
    y : numpy.ndarray
        The signal at ``t``.
    target : float
        Where it settles, in the units of ``y``.
    band : float
        The half-width of the band, in the units of ``y``.
    t0 : float
        The event the time is counted from, s.

    Returns
    -------
    float or None
        Seconds after ``t0`` from which |y − target| ≤ band at every later sample; None if
        it never stays inside.
    """
    outside = np.flatnonzero((np.abs(y - target) > band) & (t >= t0))
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return None
    return float(t[last + 1] - t0)


def rise_time(t: np.ndarray, y: np.ndarray, start: float, target: float, t0: float = 0.0,
              lo: float = 0.1, hi: float = 0.9) -> float | None:
    """How long a signal takes from ``lo`` to ``hi`` of the way from ``start`` to ``target``.

    Parameters
    ----------
    t, y : numpy.ndarray
        Sample times (s, ascending) and the signal, as for :func:`settling_time`.
    start, target : float
        Where the response starts and where it goes, in the units of ``y``.
    t0 : float
        The event, s; earlier samples are not read.
    lo, hi : float
        The fractions of the way between which the time is measured (10 % and 90 %).

    Returns
    -------
    float or None
        Seconds; None when ``start == target`` or the signal never gets to ``hi``.
    """
    span = target - start
    if span == 0:
        return None
    frac = (y - start) / span
    after = t >= t0
    i_lo = np.flatnonzero(after & (frac >= lo))
    i_hi = np.flatnonzero(after & (frac >= hi))
    if i_lo.size == 0 or i_hi.size == 0:
        return None
    return float(t[i_hi[0]] - t[i_lo[0]])


def overshoot(y: np.ndarray, start: float, target: float) -> float:
    """Percent overshoot of ``y`` beyond ``target`` for a step from ``start``."""
    span = target - start
    if span == 0:
        return 0.0
    peak = np.max((y - target) / span)
    return float(max(0.0, peak) * 100.0)


def first_peak(y: np.ndarray) -> int:
    """Index of the first local extremum of |y| (the end of its first excursion)."""
    a = np.abs(y)
    d = np.diff(a)
    down = np.flatnonzero((d[:-1] > 0) & (d[1:] <= 0))
    return int(down[0] + 1) if down.size else int(np.argmax(a))


def total_variation_rate(t: np.ndarray, u: np.ndarray) -> float:
    """Σ|Δu| over all columns divided by the duration (units of u per second)."""
    T = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    return float(np.abs(np.diff(u, axis=0)).sum() / T) if T > 0 else 0.0


def effort(t: np.ndarray, u: np.ndarray) -> float:
    """∫ Σ u_i² dt, rectangle rule on the held torques (N²·m²·s)."""
    if len(t) < 2:
        return 0.0
    sq = u[:-1] ** 2
    # Two torques: the same sum as .sum(axis=1), which is slow on a 2-wide axis (~0.2 ms).
    rows = sq[:, 0] + sq[:, 1] if sq.shape[1] == 2 else sq.sum(axis=1)
    return float(np.sum(rows * np.diff(t)))


def response_metrics(t: np.ndarray, x: np.ndarray, phi: np.ndarray, u: np.ndarray,
                     x_target: float, t0: float, x_from: float | None = None) -> dict[str, float | None]:
    """Every response metric of one episode (see the module docstring for the definitions).

    Parameters
    ----------
    t : numpy.ndarray
        (N,) sample times, s.
    x : numpy.ndarray
        (N,) position along the heading, m.
    phi : numpy.ndarray
        (N,) body pitch, rad.
    u : numpy.ndarray
        (N, 2) applied wheel torques, N·m.
    x_target : float
        The position it is held at or driven to, m.
    t0 : float
        The event the window starts at, s (a position step, the first disturbance, or 0).
    x_from : float, optional
        The reference before a position step at ``t0``; None when there is no step (a
        return to ``x_target``).

    Returns
    -------
    dict
        Metric name → value (s, m, deg, %, N·m, N²·m²·s, N·m/s as named), None where it does
        not apply or never happened (a signal that never settles). Measured on ``t >= t0``,
        except the metrics of :data:`WHOLE_EPISODE`.
    """
    mask = t >= t0
    i0 = int(np.argmax(mask)) if mask.any() else len(t)
    # Sample times ascend, so the window is a slice: views instead of copies (of 2-D rows, slow).
    after: slice | np.ndarray = slice(i0, None) if mask[i0:].all() else mask
    m: dict[str, float | None] = {}
    if x_from is not None and x_target != x_from:
        x0, step = x_from, x_target - x_from
        band = max(BAND * abs(step), POSITION_FLOOR)
        m["position_settling_time"] = settling_time(t, x, x_target, band, t0)
        m["position_rise_time"] = rise_time(t, x, x0, x_target, t0)
        m["position_overshoot_pct"] = overshoot(x[after], x0, x_target)
    else:
        x_after = x[after]
        peak = float(np.max(np.abs(x_after - x_target))) if x_after.size else 0.0
        m["position_settling_time"] = settling_time(t, x, x_target, max(BAND * peak, POSITION_FLOOR), t0)
        m["position_rise_time"] = None
        m["position_overshoot_pct"] = None
    phi_after = phi[after]
    peak_phi = float(np.max(np.abs(phi_after))) if phi_after.size else 0.0
    m["phi_settling_time"] = settling_time(t, phi, 0.0, max(BAND * peak_phi, PHI_FLOOR), t0)
    m["phi_rise_time"] = None
    if phi_after.size > 2:
        k = first_peak(phi_after - phi_after[0])
        if k > 0:
            m["phi_rise_time"] = rise_time(t[after][: k + 1], phi_after[: k + 1], float(phi_after[0]),
                                           float(phi_after[k]), t0)
    window = phi_after if phi_after.size else phi[-1:]
    m["phi_min_deg"] = float(np.degrees(window.min()))
    m["phi_max_deg"] = float(np.degrees(window.max()))
    m["max_abs_phi_deg"] = float(np.degrees(np.abs(phi).max()))  # whole episode
    m["final_position_error"] = float(abs(x[-1] - x_target))
    t_w, u_w = (t[after], u[after]) if phi_after.size else (t[-1:], u[-1:])
    m["effort"] = effort(t_w, u_w)
    m["peak_torque"] = float(np.abs(u_w).max())
    m["chattering"] = total_variation_rate(t_w, u_w)
    return m
