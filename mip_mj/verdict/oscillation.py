"""Limit-cycle detection on the applied wheel torques: a persistent oscillation at the end of
the episode, told apart from sensor noise, from a burst that decays and from a response that
is still converging.

A limit cycle is judged on the **tail**: the last half of the response window (from the
event to the end), at least :data:`MIN_TAIL_S` and at most :data:`MAX_TAIL_S` long. Each
torque channel is detrended (a least-squares cubic removed: the response still converging)
and its autocovariance (ACF) is read past its first lags (from :data:`FIRST_LAG` of the tail's
length: noise shaped by the loop has died out there, a periodic part's ACF is periodic at
every lag):

- **coherence** κ: the mean magnitude of the ACF's extrema between its zero crossings over
  the spread an N-sample ACF estimate has where the true ACF is zero (Bartlett's formula
  from the ACF's first lags: c₀/√N for white noise of variance c₀, more for coloured noise).
  Noise alone gives κ ≈ 1.2–1.4 whatever its level and colour; a periodic part adds its power
  over that spread. A periodic part counts from κ ≥ :data:`MIN_COHERENCE` on: what the
  scenario's own sensor noise explains is not an oscillation.
- **amplitude** A (N·m): of the periodic part only. A sinusoid of amplitude A has ACF
  (A²/2) cos(ωτ), so A = √(2 P), with P the extrema's mean less the share white noise of
  the tail's variance would add (:data:`NOISE_COHERENCE` · c₀/√N). For a torque flipping sign every step between ±a,
  A = √2·a (the sinusoid of the same power).
- **persistence** q: RMS of the tail's last half over its first half. A decaying burst or a
  converging response has q ≪ 1 (e^{−τ/2} over half the tail τ); a sustained or growing
  oscillation q ≳ 1 (noise ≈ 1).
- **regularity** r (Thornhill, Huang & Zhang, J. Process Control 13, 2003): every two
  successive ACF crossing intervals give one period estimate T_i; r = mean(T)/(3·std(T)),
  r > 1 being Thornhill's "regular oscillation". Reported, not a gate: a loop's own noise
  response can score r ≈ 1 (measured: 0.97–1.06 on holding robots with sensor noise).
- **sustained activity**: where the noise floor is known (none in the scenario, or the RMS the
  sensor noise drives through the linear loop, :func:`mip_mj.analysis.stability.noise_torque_rms`), the
  tail's RMS beyond :data:`NOISE_SLACK` × that floor. The sampled-data limit cycles of a
  sliding-mode law are often chaotic bursts of sign-flipping torque that regrow after each
  quiet spell: persistent but neither coherent at long lags nor regular (r ≈ 0.1–0.2).

The episode's oscillation (:func:`detect`) is the persistent (q ≥ :data:`MIN_PERSISTENCE`)
channel of largest A, coherent or sustained; A = 0 when there is none. At least
:data:`MIN_CROSSINGS` ACF crossings (four periods) must lie between FIRST_LAG and half the
tail, so periods up to ~(1/2 − FIRST_LAG)/4 of the tail (0.7 s of a 7.5 s window) are seen.

Why not Hägglund's detector (the IAE between zero crossings of the control error, counted
over a supervision window): it needs a load-disturbance size tuned per loop and counts every
noise-driven zero crossing, the failure of the torque-activity criterion this replaces; the
ACF needs no scale, and its lag-0 term gives the noise floor from the signal itself.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

#: The tail: the last TAIL_FRACTION of the response window, clipped to [MIN_TAIL_S, MAX_TAIL_S] s.
TAIL_FRACTION = 0.5
MIN_TAIL_S = 1.0
MAX_TAIL_S = 10.0
#: The trend removed from the tail (a cubic: a converging response, smooth over the tail).
TREND_DEGREE = 3
#: ACF zero crossings needed past FIRST_LAG (4 periods).
MIN_CROSSINGS = 8
#: The ACF is read from this fraction of the tail's length on (up to half of it): a periodic
#: part's ACF is periodic at every lag, noise shaped by the loop has died out there.
FIRST_LAG = 0.125
#: Last half's RMS over the first half's: below this the tail is decaying, not a limit cycle.
MIN_PERSISTENCE = 0.5
#: κ: the mean magnitude of the ACF's extrema past FIRST_LAG over Bartlett's spread of an N-sample
#: ACF estimate where the true ACF is zero, √((c₀² + 2 Σ_{0<m<BARTLETT_LAGS} c_m²)/N): c₀/√N for
#: white noise, larger for noise a lightly damped fast mode colours. Measured on the tails of
#: holding robots with sensor noise (docs/verdict-cases.md: 64 uniform draws at each of three
#: levels, 0.002–0.05 rad/s on φ̇ with noise on φ, x, ẋ, ψ̇; the 160 stable corners of the
#: paper's δ, whose fast modes at |z| 0.67–0.88 colour the noise): at most 1.36; noise-free
#: limit cycles 10–11. A periodic part counts from MIN_COHERENCE on; its power is
#: what exceeds NOISE_COHERENCE × the white-noise spread c₀/√N.
MIN_COHERENCE = 2.0
NOISE_COHERENCE = 1.2
#: Lags of the ACF whose squares make Bartlett's spread (the correlation a fast mode gives noise).
BARTLETT_LAGS = 16
#: Sustained activity counts beyond NOISE_SLACK × the RMS that the sensor noise drives through the
#: linear loop (measured tails of holding robots at three noise levels: 0.96–1.01 × the prediction).
NOISE_SLACK = 1.5
#: A tail whose detrended RMS is below this (N·m) is quiet: round-off, not an oscillation.
QUIET_RMS = 1e-9


@dataclass(frozen=True)
class Oscillation:
    """The tail's oscillation on one torque channel (or the episode's, from :func:`detect`):
    ``amplitude`` A (N·m, of the periodic part; 0 when none is coherent and persistent),
    ``period`` (s), ``regularity`` r (dimensionless), ``persistence`` q (dimensionless),
    ``channel`` (0: T1, 1: T2; −1: none), the tail's start ``t_from`` (s) and the ``coherence``
    κ (the ACF's extrema over the white-noise spread c₀/√N, dimensionless)."""

    amplitude: float
    period: float | None
    regularity: float
    persistence: float
    channel: int
    t_from: float
    coherence: float = 0.0


NONE = Oscillation(0.0, None, 0.0, 0.0, -1, math.nan)


def tail_start(t0: float, t_end: float, quiet_from: float = 0.0) -> float:
    """Where the tail begins (s): the last half of [t0, t_end], within [MIN_TAIL_S, MAX_TAIL_S],
    and not before ``quiet_from`` (the last change of what drives the robot: a disturbance's
    edge, a reference step)."""
    length = min(max(TAIL_FRACTION * (t_end - t0), MIN_TAIL_S), MAX_TAIL_S)
    return max(t_end - length, min(t0, t_end), min(quiet_from, t_end))


def judged(t_from: float, t_end: float) -> bool:
    """Whether a tail from ``t_from`` to ``t_end`` (s) is long enough to judge: MIN_TAIL_S."""
    return t_end - t_from >= MIN_TAIL_S - 1e-9


@functools.lru_cache(maxsize=8)
def _trend_basis(n: int) -> np.ndarray:
    """An orthonormal basis (n × (TREND_DEGREE + 1)) of the polynomials of degree TREND_DEGREE
    sampled at n points (a tail's length: one per scenario, so cached)."""
    x = np.linspace(-1.0, 1.0, n)
    q, _ = np.linalg.qr(np.vander(x, TREND_DEGREE + 1))
    return q


def detrended(y: np.ndarray) -> np.ndarray:
    """``y`` less its least-squares polynomial of degree TREND_DEGREE over the tail: the
    response still converging (smooth over seconds) is removed, an oscillation of four or more
    periods in the tail is not."""
    q = _trend_basis(len(y))
    return y - q @ (q.T @ y)


def autocovariance(y: np.ndarray) -> np.ndarray:
    """Unbiased autocovariance of ``y`` (mean removed by the caller) at lags 0 … len(y)//2."""
    n = len(y)
    m = n // 2 + 1
    size = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(y, size)
    acf = np.fft.irfft(f * np.conj(f), size)[:m]
    return acf / (n - np.arange(m))


def zero_crossings(c: np.ndarray) -> np.ndarray:
    """Lags (fractional, linear interpolation) where ``c`` changes sign."""
    s = np.signbit(c)
    i = np.flatnonzero(s[1:] != s[:-1])
    return i + c[i] / (c[i] - c[i + 1])


def channel(y: np.ndarray, dt: float, t_from: float = math.nan, index: int = 0) -> Oscillation:
    """The oscillation of one sampled signal ``y`` (period ``dt``, s) over its whole length."""
    n = len(y)
    if n < 4 * MIN_CROSSINGS or not np.isfinite(y).all():
        return Oscillation(0.0, None, 0.0, 0.0, index, t_from)
    return _coherent(detrended(y), dt, t_from, index)


def _coherent(e: np.ndarray, dt: float, t_from: float, index: int) -> Oscillation:
    """:func:`channel` on the detrended signal ``e``."""
    n = len(e)
    half = n // 2
    first, last = float(np.sqrt(np.mean(e[:half] ** 2))), float(np.sqrt(np.mean(e[half:] ** 2)))
    if max(first, last) < QUIET_RMS:
        return Oscillation(0.0, None, 0.0, 0.0, index, t_from)
    q = last / first if first > 0 else math.inf
    c = autocovariance(e)
    lo = max(int(n * FIRST_LAG), 1)  # past the correlation time of noise through the loop
    z = lo + zero_crossings(c[lo:])
    if len(z) < MIN_CROSSINGS + 1:
        return Oscillation(0.0, None, 0.0, q, index, t_from)
    periods = z[2:] - z[:-2]  # one period spans two crossings
    sd = float(np.std(periods))
    mean_period = float(np.mean(periods))
    r = math.inf if sd == 0 else mean_period / (3.0 * sd)
    # the ACF's extremum between each pair of crossings: the periodic part's power A²/2
    starts = np.ceil(z[:-1]).astype(int)
    ends = np.floor(z[1:]).astype(int) + 1
    keep = ends > starts
    peaks = np.maximum.reduceat(np.abs(c), starts[keep])[: keep.sum()] if keep.any() else np.zeros(0)
    # Bartlett: the spread an N-sample ACF has at a lag where the true ACF is 0, from its first lags
    floor = math.sqrt((c[0] ** 2 + 2.0 * float(np.sum(c[1:BARTLETT_LAGS] ** 2))) / n)
    coherence = float(np.mean(peaks)) / floor if peaks.size and floor > 0 else 0.0
    if coherence < MIN_COHERENCE:  # no periodic part above what noise leaves in the ACF
        return Oscillation(0.0, mean_period * dt, r, q, index, t_from, coherence)
    # the periodic part's power: the extrema less what white noise of the tail's variance adds to them
    # (Bartlett's spread would also count the periodic part's own short-lag correlation)
    amplitude = math.sqrt(2.0 * max(float(np.mean(peaks)) - NOISE_COHERENCE * float(c[0]) / math.sqrt(n), 0.0))
    return Oscillation(amplitude, mean_period * dt, r, q, index, t_from, coherence)


def sustained(e: np.ndarray, noise_rms: float) -> float:
    """The sinusoid-equivalent amplitude (N·m) of the detrended signal ``e`` beyond what noise of
    RMS ``noise_rms`` explains, with NOISE_SLACK for the linear prediction: √2·√(RMS² − (slack·σ)²)."""
    excess = float(np.mean(e ** 2)) - (NOISE_SLACK * noise_rms) ** 2
    return math.sqrt(2.0 * excess) if excess > 0 else 0.0


def detect(t: np.ndarray, u: np.ndarray, t0: float, noise_rms: np.ndarray | None = None,
           quiet_from: float = 0.0) -> Oscillation:
    """The episode's limit cycle on the applied torques ``u`` (N·m, columns T1, T2), sampled at
    ``t`` (s, uniform), over the tail of the response window from ``t0`` (not before ``quiet_from``).

    On each persistent channel (q ≥ MIN_PERSISTENCE) the amplitude is the larger of the coherent
    periodic part's (:func:`channel`) and, where ``noise_rms`` (N·m per channel: what the
    scenario's sensor noise drives through the loop, :func:`mip_mj.analysis.stability.noise_torque_rms`;
    zeros without noise) is known, the :func:`sustained` activity beyond it: a chaotic or
    bursting oscillation has no coherent ACF at long lags but does not die out either. None:
    the noise floor is unknown (a controller without a small-signal law), the coherent part
    alone counts. The channel of largest amplitude is returned; A = 0 when none oscillates
    (with the most coherent channel's measurements)."""
    if len(t) < 2:
        return NONE
    t_from = tail_start(t0, float(t[-1]), quiet_from)
    i0 = min(int(np.searchsorted(t, t_from)), len(t) - 1)
    dt = float(t[1] - t[0])
    best = found = Oscillation(0.0, None, 0.0, 0.0, -1, float(t[i0]))
    for j in range(u.shape[1]):
        y = np.ascontiguousarray(u[i0:, j])
        if len(y) < 4 * MIN_CROSSINGS or not np.isfinite(y).all():
            continue
        e = detrended(y)
        osc = _coherent(e, dt, float(t[i0]), j)
        if osc.coherence > best.coherence:
            best = dataclasses.replace(osc, amplitude=0.0)
        if osc.persistence < MIN_PERSISTENCE:
            continue
        amplitude = osc.amplitude
        if noise_rms is not None:
            amplitude = max(amplitude, sustained(e, float(noise_rms[j])))
        if amplitude > found.amplitude:
            found = dataclasses.replace(osc, amplitude=amplitude)
    return found if found.amplitude > 0 else best
