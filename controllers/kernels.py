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
from dataclasses import dataclass

import numpy as np

from mip_mj.numba_cache import cached_njit

#: Law numbers understood by :func:`control`.
STATE_FEEDBACK, UNIT_VECTOR_SMC, SURFACE_SMC, PID_CASCADE = LAWS = range(4)


@dataclass(frozen=True)
class Layout:
    """The named slots of one law's parameter array, in order: ``(name, size)``, size None for
    a slot whose length the array itself says (it can only come last but for slots read
    from its own offsets). The controller packs by name (:meth:`pack`); the kernel reads at
    the offsets :meth:`offsets` gives, bound to module constants below."""

    law: int
    slots: tuple[tuple[str, int | None], ...]

    def offsets(self) -> tuple[int, ...]:
        """Each slot's offset, up to the first slot of variable size (inclusive)."""
        out, at = [], 0
        for _, size in self.slots:
            out.append(at)
            if size is None:
                break
            at += size
        return tuple(out)

    def pack(self, **values: float | np.ndarray) -> np.ndarray:
        """The parameter array from one value per slot, by name (matrices row-major), float64."""
        names = [name for name, _ in self.slots]
        if sorted(values) != sorted(names):
            raise ValueError(f"law {self.law}: parameters {sorted(values)}, expected {names}")
        parts = [np.ravel(np.asarray(values[name], dtype=float)) for name in names]
        for (name, size), part in zip(self.slots, parts, strict=True):
            if size is not None and part.size != size:
                raise ValueError(f"law {self.law}: {name} has {part.size} values, expected {size}")
        return np.concatenate(parts)


STATE_FEEDBACK_PARAMS = Layout(STATE_FEEDBACK, (("K", 12),))
UNIT_VECTOR_SMC_PARAMS = Layout(UNIT_VECTOR_SMC, (("K", 12), ("S", 12), ("alpha", 1), ("beta", 1),
                                                  ("epsilon", 1), ("k", 1), ("delta", 1)))
SURFACE_SMC_PARAMS = Layout(SURFACE_SMC, (("k", 1), ("eta", 1), ("delta", 1), ("dt", 1), ("SB_inv", 4),
                                          ("nz", 1), ("integrated", None), ("S", None), ("G", None)))
PID_CASCADE_PARAMS = Layout(PID_CASCADE, (("k_px", 1), ("k_dx", 1), ("k_ix", 1), ("k_pphi", 1), ("k_dphi", 1),
                                          ("k_ppsi", 1), ("k_dpsi", 1), ("max_tilt", 1), ("dt", 1)))
#: Each law's layout, by law number.
LAYOUTS = {layout.law: layout for layout in
           (STATE_FEEDBACK_PARAMS, UNIT_VECTOR_SMC_PARAMS, SURFACE_SMC_PARAMS, PID_CASCADE_PARAMS)}

# The offsets the kernels read (numba freezes module constants at compile time).
(SF_K,) = STATE_FEEDBACK_PARAMS.offsets()
UV_K, UV_S, UV_ALPHA, UV_BETA, UV_EPSILON, UV_GAIN, UV_DELTA = UNIT_VECTOR_SMC_PARAMS.offsets()
SS_K, SS_ETA, SS_DELTA, SS_DT, SS_SB_INV, SS_NZ, SS_INTEGRATED = SURFACE_SMC_PARAMS.offsets()
(PID_KPX, PID_KDX, PID_KIX, PID_KPPHI, PID_KDPHI, PID_KPPSI, PID_KDPSI, PID_MAX_TILT,
 PID_DT) = PID_CASCADE_PARAMS.offsets()


@cached_njit(inline="always")
def state_feedback(t, x, r, p, z, u, sig):
    """u = −K e = K (r − x) (eq. 45); p = K (2×6) row-major; sig = u."""
    for i in range(2):
        acc = 0.0
        for j in range(6):
            acc += p[SF_K + 6 * i + j] * (r[j] - x[j])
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
        k1 += p[UV_K + j] * e
        k2 += p[UV_K + 6 + j] * e
        s1 += p[UV_S + j] * e
        s2 += p[UV_S + 6 + j] * e
    gamma = (p[UV_ALPHA] * math.sqrt(ee) + p[UV_EPSILON] + p[UV_GAIN]) / (1.0 - p[UV_BETA])  # eq. 38
    denom = math.hypot(s1, s2) + p[UV_DELTA]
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
    nz = int(p[SS_NZ])
    na = 6 + nz
    off = SS_INTEGRATED + nz  # S (2×na), then G (2×na)
    s1 = s2 = g1 = g2 = 0.0
    for j in range(na):
        xa = z[j] if j < nz else x[j - nz] - r[j - nz]
        s1 += p[off + j] * xa
        s2 += p[off + na + j] * xa
        g1 += p[off + 2 * na + j] * xa
        g2 += p[off + 3 * na + j] * xa
    ueq1, ueq2 = -g1, -g2
    gain = p[SS_K] + p[SS_ETA] / (math.hypot(s1, s2) + p[SS_DELTA])
    sb = SS_SB_INV
    sw1 = -gain * (p[sb] * s1 + p[sb + 1] * s2)  # −(SB)⁻¹ (k + η/(‖s‖ + δ)) s
    sw2 = -gain * (p[sb + 2] * s1 + p[sb + 3] * s2)
    u[0], u[1] = ueq1 + sw1, ueq2 + sw2
    for j in range(nz):
        i = int(p[SS_INTEGRATED + j])
        z[j] += (x[i] - r[i]) * p[SS_DT]
    sig[0], sig[1], sig[2], sig[3], sig[4], sig[5] = s1, s2, ueq1, ueq2, sw1, sw2


@cached_njit(inline="always")
def pid_cascade(t, x, r, p, z, u, sig):
    """Cascade PID (controllers/pid.py); p = [k_px, k_dx, k_ix, k_pφ, k_dφ, k_pψ, k_dψ,
    max_tilt, dt]; z = [∫e_x]; sig = (φ_ref, ∫e_x, T̄, T1 − T2)."""
    ex, exd = x[0] - r[0], x[1] - r[1]
    max_tilt = p[PID_MAX_TILT]
    phi_ref = -(p[PID_KPX] * ex + p[PID_KDX] * exd + p[PID_KIX] * z[0])
    if abs(phi_ref) < max_tilt:
        z[0] += ex * p[PID_DT]  # anti-windup: integrate only while unclipped
    else:
        phi_ref = min(max(phi_ref, -max_tilt), max_tilt)
    t_mean = p[PID_KPPHI] * (x[4] - r[4] - phi_ref) + p[PID_KDPHI] * (x[5] - r[5])
    t_diff = -2.0 * (p[PID_KPPSI] * (x[2] - r[2]) + p[PID_KDPSI] * (x[3] - r[3]))
    u[0] = t_mean + 0.5 * t_diff
    u[1] = t_mean - 0.5 * t_diff
    sig[0], sig[1], sig[2], sig[3] = phi_ref, z[0], t_mean, t_diff


@cached_njit(inline="always")
def control(law, t, x, r, p, z, u, sig):
    """Run control law number ``law`` (:data:`STATE_FEEDBACK` ...); an unknown number raises
    (:class:`mip_mj.controllers.base.Kernel` refuses one before it gets here)."""
    if law == STATE_FEEDBACK:
        state_feedback(t, x, r, p, z, u, sig)
    elif law == UNIT_VECTOR_SMC:
        unit_vector_smc(t, x, r, p, z, u, sig)
    elif law == SURFACE_SMC:
        surface_smc(t, x, r, p, z, u, sig)
    elif law == PID_CASCADE:
        pid_cascade(t, x, r, p, z, u, sig)
    else:
        raise ValueError("unknown control law number")
