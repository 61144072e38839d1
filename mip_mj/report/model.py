"""The model sections: the linear model (eqs. 19–28) beside the paper's printed poles, the
MuJoCo robot against that model, and the H₂ gain (eqs. 40–47) beside the paper's K."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from mip_mj import controllers
from mip_mj.controllers.h2 import PAPER_Q, PAPER_R, H2StateFeedback
from mip_mj.report.markdown import Section, fmt_pole, md_table
from mip_mj.robot.fidelity import growth_rate, pulse_response
from mip_mj.robot.linear import coefficients, open_loop_poles, state_space
from mip_mj.robot.paper import PAPER_K, PAPER_POLES, PAPER_UNSTABLE_POLE
from mip_mj.robot.params import NOMINAL


def nominal_h2() -> H2StateFeedback:
    """The H₂ state feedback with its default weights on the Table 1 model, at 1 kHz."""
    A, B = state_space(NOMINAL)
    return controllers.make("h2", A, B, 0.001)


def linear_model() -> Section:
    """a1, a2, b1, b3, b5 (eqs. 21–28) and the open-loop poles [1/s] of the Table 1 model,
    beside the paper's printed unstable pole. Numbers: ``"linear"``."""
    c = coefficients(NOMINAL)
    poles = open_loop_poles(NOMINAL)
    numbers = {"a1": c.a1, "a2": c.a2, "b1": c.b1, "b3": c.b3, "b5": c.b5, "unstable_pole": poles.real.max()}
    lines = ["## Linear model (eqs. 19–28, Table 1)", "",
             md_table(["quantity", "this project", "paper"], [
                 ["a1 [m·s⁻²/rad]", f"{c.a1:.3f}", "—"], ["a2 [s⁻²]", f"{c.a2:.3f}", "—"],
                 ["b1 = b2 [m·s⁻²/N·m]", f"{c.b1:.3f}", "—"], ["b3 = b4 [rad·s⁻²/N·m]", f"{c.b3:.3f}", "—"],
                 ["b5 = b6 [rad·s⁻²/N·m]", f"{c.b5:.3f}", "—"],
                 ["open-loop poles [1/s]", ", ".join(fmt_pole(p) for p in poles),
                  f"0, 0, 0, 0, ±{PAPER_UNSTABLE_POLE}"]]),
             "", f"The paper's ±{PAPER_UNSTABLE_POLE} s⁻¹ does not follow from its own Table 1 and eqs. 21–28: "
             f"they give a2 = {c.a2:.2f} s⁻², so ±√a2 = ±{np.sqrt(c.a2):.4f} s⁻¹; ±{PAPER_UNSTABLE_POLE} would need "
             f"a2 = {PAPER_UNSTABLE_POLE ** 2:.2f}. (Eqs. 16 and 27 as printed give the b5 above; "
             "the two denominators of eqs. 21 and 22 are the same number.)", ""]
    return Section(lines, {"linear": numbers})


def mujoco_fidelity(quick: bool) -> Section:
    """The MuJoCo robot against eq. 19 on Table 1 and on ±25 % draws (seeds 1–2 quick,
    1–5 otherwise): open-loop tilt growth rate [1/s] against √a2, and the relative error of
    the response to a wheel-torque pulse in ẋ (b1), φ̇ (b5) and ψ̇ (b3). Numbers: ``"fidelity"``."""
    rows, fid = [], []
    for label, p in [("Table 1", NOMINAL)] + [(f"±25 % draw, seed {s}", NOMINAL.randomized(s))
                                              for s in range(1, 3 if quick else 6)]:
        rate, expected = growth_rate(p), float(np.sqrt(coefficients(p).a2))
        mj, lin = pulse_response(p, (0.01, 0.01))
        mjy, liny = pulse_response(p, (0.01, -0.01))
        fid.append({"params": label, "growth": rate, "sqrt_a2": expected})
        rows.append([label, f"{rate:.4f}", f"{expected:.4f}", f"{100 * (rate / expected - 1):+.2f} %",
                     f"{100 * (mj[1] / lin[1] - 1):+.2f} %", f"{100 * (mj[5] / lin[5] - 1):+.2f} %",
                     f"{100 * (mjy[3] / liny[3] - 1):+.2f} %"])
    lines = ["## The MuJoCo robot against the linear model", "",
             "Open-loop growth rate of the tilt released from 1e-4 rad (fitted 0.3–0.6 s) against √a2 of the same "
             "parameter set, and the response 15 ms after a 5 ms, 0.01 N·m wheel-torque pulse against eq. 19 "
             "(ẋ and φ̇ for T1 = T2, ψ̇ for T1 = −T2).", "",
             md_table(["parameters", "growth [1/s]", "√a2 [1/s]", "error", "ẋ (b1)", "φ̇ (b5)", "ψ̇ (b3)"], rows),
             ""]
    return Section(lines, {"fidelity": fid})


def _by_real_part(poles: Iterable[complex]) -> list[complex]:
    """Poles sorted by real, then imaginary part."""
    return sorted(poles, key=lambda z: (z.real, z.imag))


def h2_gain() -> Section:
    """The H₂ gain K (N·m per state unit) and closed-loop poles [1/s] computed on Table 1,
    beside the paper's printed K and poles (Section IV). Numbers: ``"K"``."""
    h2 = nominal_h2()
    weights = ", ".join(f"{q:g}" for q in PAPER_Q)
    lines = ["## H₂ state feedback (eqs. 40–47)", "",
             f"Default weights Q = diag({weights}), R = {PAPER_R:g}·I "
             "(fitted to the paper's printed K; the paper does not print its weights).", "",
             md_table(["row", "K computed", "K paper"],
                      [[f"T{i + 1}", " ".join(f"{v:.4f}" for v in h2.K[i]), " ".join(f"{v:.4f}" for v in PAPER_K[i])]
                       for i in range(2)]),
             "", f"max |K − K_paper| = {np.abs(h2.K - PAPER_K).max():.1e}.", "",
             md_table(["closed-loop poles (computed, Table 1 model)", "paper (Section IV)"],
                      [[fmt_pole(a), fmt_pole(b)] for a, b in zip(_by_real_part(h2.closed_loop_poles()),
                                                                  _by_real_part(PAPER_POLES), strict=True)]),
             "", "Same pattern (two fast real poles from the pitch-rate gain, a slow complex pair and two slow real "
             "poles); the fast poles differ because the paper's model numbers differ from its Table 1 (above).", ""]
    return Section(lines, {"K": h2.K.tolist()})
