"""The built-in control laws as compiled kernels (numba ``@njit``, no fastmath).

The Python controller classes and the compiled episode loop (:mod:`mip_mj.sim.compiled_loop`)
call the same machine code, so both paths give bit-identical torques. Every law has the
signature ``law(t, x, r, p, z, u, sig)``: time t (s), state x and reference r (paper state,
eq. 13), its parameters p and internal state z (float64 arrays, z updated in place), and
writes the wheel torques u = [T1, T2] (N·m) and the logged signals sig. Sums run in a fixed
sequential order (no BLAS), so the result does not depend on the machine's vector width.
"""

from __future__ import annotations

import math

import numpy as np

from mip_mj.numba_cache import cached_njit

#: Law numbers understood by :func:`control`.
STATE_FEEDBACK, UNIT_VECTOR_SMC, SURFACE_SMC, PID_CASCADE = range(4)


@cached_njit(inline="always")
def state_feedback(t, x, r, p, z, u, sig):
    """u = −K e = K (r − x) (eq. 45); p = K (2×6) row-major; sig = u."""
    for i in range(2):
        acc = 0.0
        for j in range(6):
            acc += p[6 * i + j] * (r[j] - x[j])
        u[i] = acc
        sig[i] = acc


@cached_njit(inline="always")
def unit_vector_smc(t, x, r, p, z, u, sig):
    """u = −K e − γ(‖e‖) s/(‖s‖ + δ), s = 2BᵀP e (eqs. 33, 38, 39, 45).

    p = [K (2×6), S (2×6) row-major, α, β, ε, k, δ]; sig = (u_eq, u_sw, s, γ)."""
    k1 = k2 = s1 = s2 = ee = 0.0
    for j in range(6):
        e = x[j] - r[j]
        ee += e * e
        k1 += p[j] * e
        k2 += p[6 + j] * e
        s1 += p[12 + j] * e
        s2 += p[18 + j] * e
    gamma = (p[24] * math.sqrt(ee) + p[26] + p[27]) / (1.0 - p[25])  # eq. 38
    denom = math.hypot(s1, s2) + p[28]
    scale = -gamma / denom if denom > 0 else 0.0  # eq. 39 (unit vector when δ = 0)
    u[0] = -k1 + scale * s1  # eq. 33: u_eq (eq. 45) + u_sw
    u[1] = -k2 + scale * s2
    sig[0], sig[1], sig[2], sig[3] = -k1, -k2, scale * s1, scale * s2
    sig[4], sig[5], sig[6] = s1, s2, gamma


@cached_njit(inline="always")
def surface_smc(t, x, r, p, z, u, sig):
    """u = −(SB)⁻¹ (S A e + k s + η s/(‖s‖ + δ)) on [∫e_i, e] (see controllers/surface.py).

    p = [k, η, δ, dt, (SB)⁻¹ (2×2), nz, the nz integrated indices, S (2×na), G (2×na)]
    with na = 6 + nz; z = the nz integrals; sig = (s, u_eq, u_sw)."""
    nz = int(p[8])
    na = 6 + nz
    off = 9 + nz
    s1 = s2 = g1 = g2 = 0.0
    for j in range(na):
        xa = z[j] if j < nz else x[j - nz] - r[j - nz]
        s1 += p[off + j] * xa
        s2 += p[off + na + j] * xa
        g1 += p[off + 2 * na + j] * xa
        g2 += p[off + 3 * na + j] * xa
    ueq1, ueq2 = -g1, -g2
    gain = p[0] + p[1] / (math.hypot(s1, s2) + p[2])
    sw1 = -gain * (p[4] * s1 + p[5] * s2)  # −(SB)⁻¹ (k + η/(‖s‖ + δ)) s
    sw2 = -gain * (p[6] * s1 + p[7] * s2)
    u[0], u[1] = ueq1 + sw1, ueq2 + sw2
    for j in range(nz):
        i = int(p[9 + j])
        z[j] += (x[i] - r[i]) * p[3]
    sig[0], sig[1], sig[2], sig[3], sig[4], sig[5] = s1, s2, ueq1, ueq2, sw1, sw2


@cached_njit(inline="always")
def pid_cascade(t, x, r, p, z, u, sig):
    """Cascade PID (controllers/pid.py); p = [k_px, k_dx, k_ix, k_pφ, k_dφ, k_pψ, k_dψ,
    max_tilt, dt]; z = [∫e_x]; sig = (φ_ref, ∫e_x, T̄, T1 − T2)."""
    ex, exd = x[0] - r[0], x[1] - r[1]
    max_tilt = p[7]
    phi_ref = -(p[0] * ex + p[1] * exd + p[2] * z[0])
    if abs(phi_ref) < max_tilt:
        z[0] += ex * p[8]  # anti-windup: integrate only while unclipped
    else:
        phi_ref = min(max(phi_ref, -max_tilt), max_tilt)
    t_mean = p[3] * (x[4] - r[4] - phi_ref) + p[4] * (x[5] - r[5])
    t_diff = -2.0 * (p[5] * (x[2] - r[2]) + p[6] * (x[3] - r[3]))
    u[0] = t_mean + 0.5 * t_diff
    u[1] = t_mean - 0.5 * t_diff
    sig[0], sig[1], sig[2], sig[3] = phi_ref, z[0], t_mean, t_diff


@cached_njit(inline="always")
def control(law, t, x, r, p, z, u, sig):
    """Run control law number ``law`` (:data:`STATE_FEEDBACK` ...)."""
    if law == STATE_FEEDBACK:
        state_feedback(t, x, r, p, z, u, sig)
    elif law == UNIT_VECTOR_SMC:
        unit_vector_smc(t, x, r, p, z, u, sig)
    elif law == SURFACE_SMC:
        surface_smc(t, x, r, p, z, u, sig)
    else:
        pid_cascade(t, x, r, p, z, u, sig)


def pack(*parts: float | np.ndarray) -> np.ndarray:
    """A parameter array: scalars and matrices (row-major) concatenated, float64."""
    return np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in parts])
