"""An episode's outcome: its metrics, one signed robustness value per requirement, the
verdict and the margin. (The paper's Table 2 values shown beside them are in :mod:`mip_mj.paper`.)

The requirements (``success`` in the scenario, each optional but the fall and the tilt):

=================  ===========================================================  ==========
name               holds when                                                   window
=================  ===========================================================  ==========
fall               the episode ends upright (|φ| ≤ fall_angle, finite state)    whole
tilt               max |φ| ≤ max_abs_phi                                         whole
final_position     |x − x_ref| ≤ max_final_position_error at the end            end
position_settling  position settled within max_settling_time                    event →
phi_settling       pendulum settled within max_settling_time                    event →
oscillation        no limit cycle of the torques above max_oscillation (N·m)    tail
heading            |ψ − ψ_ref| (wrapped) ≤ max_heading_error                     tail
stability          the robot's own sampled small-signal loop is asymptotically   (model)
                   stable (:mod:`mip_mj.stability`), excited or not
=================  ===========================================================  ==========

The tail is the last half of the response window, and after the last change of what drives
the robot (:func:`quiet_from`: a pulse's end, a reference step); a tail shorter than 1 s
(:data:`mip_mj.oscillation.MIN_TAIL_S`) is not judged for oscillation.

**Robustness values.** Each requirement "v ≤ L" is the signal temporal logic formula
G (v ≤ L) over its window, whose robustness is L − max v (Donzé & Maler 2010; what ``rtamt``
computes, tests/test_outcome.py checks it). Here it is normalized by L and kept in (−1, 1]:
1 − v/L while it holds (1 = nothing used, 0 = on the limit) and L/v − 1 once it fails
(a monotone transform with the same sign and zero, so a badly failing bound stays above a
fall). The fall's value is 1 − max|φ|/fall_angle while the robot stays up, and −1 − (the
fraction of the episode lost) once it falls or diverges (in [−2, −1]: the earlier, the worse);
an episode that raised or was interrupted scores the same on ``completed``. The stability
value is 1 − ρ_fast while stable, 1/ρ − 1 once not (:attr:`mip_mj.stability.Modes.robustness`).
The **margin** is the minimum over the requirements, so margin ≥ 0 ⇔ PASS (up to a value
exactly on its limit). A fall is reported as a fall only: the requirements that need the
episode's end (final position, settling, oscillation, heading) are not evaluated on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mip_mj.controllers import SmallSignal
from mip_mj.metrics import response_metrics
from mip_mj.oscillation import detect, judged, tail_start
from mip_mj.scenario import Scenario
from mip_mj.stability import Modes, noise_torque_rms, robot_modes
from mip_mj.trajectory import STATE_NAMES, Trajectory

#: Margin of an episode that raised instead of finishing (the most negative possible).
ERROR_MARGIN = -2.0

#: Every requirement's name, in the order they are reported.
REQUIREMENTS = ("fall", "completed", "tilt", "final_position", "position_settling", "phi_settling", "oscillation",
                "heading", "stability")
#: The metrics the verdict adds to :func:`mip_mj.metrics.response_metrics`'s (None when not measured).
VERDICT_METRICS = ("oscillation_amplitude", "oscillation_period", "oscillation_coherence", "oscillation_regularity",
                   "oscillation_persistence", "noise_torque_rms", "heading_error", "sampled_rho", "sampled_rho_fast")


@dataclass(frozen=True)
class Requirement:
    """One requirement's measurement: ``value`` (in ``unit``; None: could not be measured) against
    ``limit``, its signed ``robustness`` (see the module docstring), whether it ``holds``, and
    the one-line ``failure`` shown when it does not."""

    name: str
    value: float | None
    limit: float | None
    unit: str
    robustness: float
    holds: bool
    failure: str = ""


@dataclass
class Outcome:
    """Metrics (:func:`mip_mj.metrics.response_metrics` and :data:`VERDICT_METRICS`), the event
    time (s) they are measured from, the episode's status and its requirements."""

    metrics: dict[str, float | None]
    event_time: float = 0.0
    status: str = "ok"
    requirements: dict[str, Requirement] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return all(r.holds for r in self.requirements.values())

    @property
    def failures(self) -> list[str]:
        """One line per failed requirement; a fall (or an error) alone when the episode ended early."""
        failed = [r for r in self.requirements.values() if not r.holds]
        early = [r for r in failed if r.name in ("fall", "completed")]
        return [r.failure for r in (early or failed)]

    @property
    def margins(self) -> dict[str, float]:
        """Each requirement's robustness value."""
        return {k: r.robustness for k, r in self.requirements.items()}

    @property
    def margin(self) -> float:
        """The smallest robustness value (the module docstring); 1.0 with no requirement."""
        return min(self.margins.values(), default=1.0)

    @property
    def nearest(self) -> str | None:
        """The requirement the margin comes from."""
        m = self.margins
        return min(m, key=m.__getitem__) if m else None


def bound_margin(value: float | None, limit: float) -> float:
    """Normalized robustness of ``value ≤ limit``: 1 − v/L when it holds, L/v − 1 when it does
    not (None, e.g. never settled, or inf: −1)."""
    if value is None or not math.isfinite(value):
        return -1.0
    if value <= limit:
        return 1.0 - value / limit
    return limit / value - 1.0


def bound(name: str, value: float | None, limit: float, unit: str, failure: str) -> Requirement:
    """The requirement ``value ≤ limit`` (None: never met)."""
    holds = value is not None and value <= limit
    return Requirement(name, value, limit, unit, bound_margin(value, limit), holds, "" if holds else failure)


def event_time(scenario: Scenario) -> float:
    """When the response being measured starts: the position step if there is one, else the
    first disturbance, else t = 0 (balancing from the initial state)."""
    if scenario.reference.x.value != 0.0:
        return scenario.reference.x.start
    if scenario.disturbances:
        return min(d.start for d in scenario.disturbances)
    return 0.0


def quiet_from(scenario: Scenario) -> float:
    """The last time (s) what drives the robot changes: a disturbance's last edge (a step's or a
    noise's start, a pulse's end, an impulse), a reference step. The tail starts no earlier."""
    edges = [scenario.reference.x.start if scenario.reference.x.value else 0.0,
             scenario.reference.psi.start if scenario.reference.psi.value else 0.0]
    for d in scenario.disturbances:
        edges.append(d.start + (d.duration or 0.0) if d.shape in ("pulse", "noise") else d.start)
    return max(edges)


def noise_driven(scenario: Scenario, t_from: float) -> bool:
    """Whether a noise disturbance acts after ``t_from`` (its torque activity has no floor here)."""
    T = scenario.sim.duration
    return any(d.shape == "noise" and d.start + (d.duration or T) > t_from for d in scenario.disturbances)


def heading_error(scenario: Scenario, t: np.ndarray, psi: np.ndarray, t_from: float) -> float:
    """max |ψ − ψ_ref| (rad, wrapped to [0, π]) over ``t ≥ t_from``."""
    ref = scenario.reference.psi
    m = t >= t_from
    err = psi[m] - np.where(t[m] >= ref.start, ref.value, 0.0)
    return float(np.max(np.abs(np.angle(np.exp(1j * err))))) if err.size else 0.0


def _ended_early(scenario: Scenario, traj: Trajectory, max_abs_phi_deg: float) -> Requirement:
    """The fall requirement (or ``completed``, for an error or an interruption)."""
    s = scenario.success
    if traj.status == "ok":
        value = math.radians(max_abs_phi_deg)
        return Requirement("fall", value, s.fall_angle, "rad", 1.0 - value / s.fall_angle, True)
    lost = 1.0 - traj.duration / scenario.sim.duration
    name = "fall" if traj.status in ("fallen", "diverged") else "completed"
    return Requirement(name, None, s.fall_angle if name == "fall" else None, "rad" if name == "fall" else "",
                       -1.0 - min(max(lost, 0.0), 1.0), False, f"{traj.status}: {traj.reason}")


def evaluate(scenario: Scenario, traj: Trajectory, law: SmallSignal | None = None) -> Outcome:
    """Metrics of ``traj`` and the requirements of ``scenario``. ``law``: the controller's
    small-signal law (:meth:`mip_mj.controllers.Controller.small_signal`) for the stability
    requirement; None leaves it out (a controller without one)."""
    t0 = event_time(scenario)
    n = traj.n
    t = traj.t[:n]
    m = response_metrics(t, traj.column("x"), traj.column("phi"), traj.u[:n],
                         scenario.reference.x.value, min(t0, float(t[-1])),
                         x_from=0.0 if scenario.reference.x.value != 0.0 else None)
    m.update(dict.fromkeys(VERDICT_METRICS))
    out = Outcome(metrics=m, event_time=t0, status=traj.status)
    s, req = scenario.success, out.requirements
    first = _ended_early(scenario, traj, m["max_abs_phi_deg"])
    req[first.name] = first
    phi_limit = math.degrees(s.max_abs_phi)
    req["tilt"] = bound("tilt", m["max_abs_phi_deg"], phi_limit, "deg",
                        f"max |phi| {m['max_abs_phi_deg']:.2f} deg > {phi_limit:.2f} deg")
    if traj.status == "ok":
        _response(scenario, traj, out, t0, noise_floor(scenario, traj, law))
    if s.sampled_stability and law is not None:
        modes = robot_modes(law, traj.params, scenario.sim.control_period, scenario.sim.control_delay)
        m["sampled_rho"], m["sampled_rho_fast"] = modes.rho, modes.rho_fast
        req["stability"] = _stability(modes)
    return out


def noise_floor(scenario: Scenario, traj: Trajectory, law: SmallSignal | None) -> np.ndarray | None:
    """The torque RMS (N·m per wheel) the scenario's sensor noise explains: zeros without noise,
    else the linear loop's prediction on the robot, or, where the robot's loop is unstable (no
    steady state), on the model the controller was designed on. None: no small-signal law."""
    std = np.array([scenario.sensor_noise.std.get(k, 0.0) for k in STATE_NAMES])
    if not std.any():
        return np.zeros(2)
    if law is None:
        return None
    sim = scenario.sim
    for params in (traj.params, scenario.design_params()):
        rms = noise_torque_rms(law, params, sim.control_period, sim.control_delay, std)
        if rms is not None:
            return rms
    return None


def _response(scenario: Scenario, traj: Trajectory, out: Outcome, t0: float, noise: np.ndarray | None) -> None:
    """The requirements read from an episode that ran to its end (``noise``: :func:`noise_floor`)."""
    s, m, req = scenario.success, out.metrics, out.requirements
    if s.max_final_position_error is not None:
        req["final_position"] = bound("final_position", m["final_position_error"], s.max_final_position_error, "m",
                                      f"final position error {m['final_position_error']:.3f} m > "
                                      f"{s.max_final_position_error} m")
    if s.max_settling_time is not None:
        for key in ("position_settling", "phi_settling"):
            v = m[f"{key}_time"]
            shown = "never" if v is None else f"{v:.2f} s"
            req[key] = bound(key, v, s.max_settling_time, "s", f"{key} time {shown} > {s.max_settling_time} s")
    n = traj.n
    t = traj.t[:n]
    t_end, quiet = float(t[-1]), quiet_from(scenario)
    t_from = tail_start(t0, t_end, quiet)
    if noise_driven(scenario, t_from):
        noise = None
    m["noise_torque_rms"] = None if noise is None else float(np.max(noise))
    osc = detect(t, traj.u[:n], t0, noise, quiet) if judged(t_from, t_end) else None
    if osc is not None:
        m.update(oscillation_amplitude=osc.amplitude, oscillation_period=osc.period,
                 oscillation_coherence=osc.coherence, oscillation_regularity=osc.regularity,
                 oscillation_persistence=osc.persistence)
    if s.max_oscillation is not None and osc is not None:
        period = "" if osc.period is None else f", period {1e3 * osc.period:.3g} ms"
        req["oscillation"] = bound("oscillation", osc.amplitude, s.max_oscillation, "N·m",
                                   f"limit cycle: torque T{osc.channel + 1} oscillates at {osc.amplitude:.3g} N·m"
                                   f"{period} from t = {osc.t_from:.2f} s to the end (> {s.max_oscillation:g} N·m)")
    m["heading_error"] = err = heading_error(scenario, t, traj.state[:n, STATE_NAMES.index("psi")], t_from)
    if s.max_heading_error is not None:
        req["heading"] = bound("heading", err, s.max_heading_error, "rad",
                               f"heading error {err:.3f} rad > {s.max_heading_error:g} rad after t = {t_from:.2f} s")


def _stability(modes: Modes) -> Requirement:
    """The stability requirement from the robot's sampled-loop modes."""
    failure = "" if modes.stable else (
        f"sampled loop unstable on this robot: spectral radius {modes.rho:.4f} ≥ 1 (the small-signal analysis "
        "predicts a limit cycle or a fall once excited)")
    return Requirement("stability", modes.rho_fast if modes.stable else modes.rho, 1.0, "", modes.robustness,
                       modes.stable, failure)
