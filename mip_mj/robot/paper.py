"""Every number the paper prints, each with where it prints it.

Paper: "H2 Sliding Mode Controller Design for Mobile Inverted Pendulum System". These are
the paper's printed values, kept for comparison only: the report and the episode summaries
show them beside what this project computes, in columns labelled "paper", and none of them
enters a result. The one set that is an input rather than a result is Table 1, the nominal
robot, from which :class:`mip_mj.robot.params.MipParams` takes its defaults.

Not here because the paper does not print them: the H₂ weights. The ``PAPER_Q``,
``PAPER_R`` in :mod:`mip_mj.controllers.h2` were fitted to reproduce the printed gain
:data:`PAPER_K` and stay with the controller.
"""

from __future__ import annotations

import numpy as np

#: Table 1, "Nominal values of the system parameters", by the paper's symbol, SI units:
#: masses kg, lengths m, inertias kg·m², g m·s⁻².
PAPER_TABLE1: dict[str, float] = {
    "M_b": 0.502,  # body mass, kg
    "M_w": 0.054,  # one wheel's mass, kg
    "h": 0.31,  # body COM height above the axle, m
    "R": 0.065,  # wheel radius, m
    "l": 0.18,  # half track: axle centre to each wheel, m
    "I_x": 9.1196e-4,  # body pitch inertia, kg·m²
    "I_z": 6.693e-3,  # body yaw inertia, kg·m²
    "I_a": 2.851585e-5,  # wheel inertia about the axle, kg·m²
    "g": 9.81,  # gravity, m·s⁻²
}

#: The open-loop unstable pole (1/s), printed after eq. 20 (Section II) as the eigenvalues
#: {0, 0, −10.9719, 10.9719, 0, 0}. It does not follow from the paper's own Table 1 and
#: eqs. 21–28 (they give √a2 = 12.1669 1/s); shown only beside the computed value.
PAPER_UNSTABLE_POLE = 10.9719

#: The H₂ state-feedback gain K of eq. 46 (rows T1, T2 in N·m per state unit), printed in
#: Section IV.
PAPER_K = np.array(
    [
        [-1.1181, -1.4113, 0.7906, 0.7916, -5.3592, -1.2632],
        [-1.1181, -1.4113, -0.7906, -0.7916, -5.3592, -1.2632],
    ]
)

#: The closed-loop eigenvalues (1/s) under the H₂ sliding mode controller, printed in Section IV.
PAPER_POLES = (-1070.739, -733.323, -2.273 + 1.784j, -2.273 - 1.784j, -1.395, -1.000)

#: Table 2, "Comparison among IBSMC, optimal sliding mode control and H₂ sliding mode
#: controller", by controller registry name and :func:`mip_mj.verdict.metrics.response_metrics` key:
#: settling and rise times in s, overshoot in %, pendulum deviation in degrees. The ``smc``
#: row (SMC alone, position and pendulum settling times only) is from the Section IV text.
PAPER_TABLE2: dict[str, dict[str, float | None]] = {
    "ibsmc": {"position_settling_time": 24.421, "position_rise_time": 1.278, "position_overshoot_pct": 6.0205,
              "phi_settling_time": 14.2409, "phi_rise_time": 1.8566, "phi_min_deg": -14.33, "phi_max_deg": 11.3},
    "optimal_smc": {"position_settling_time": 5.0, "position_rise_time": 1.9, "position_overshoot_pct": 0.2,
                    "phi_settling_time": 5.0, "phi_rise_time": 0.2, "phi_min_deg": -1.9, "phi_max_deg": 2.2},
    "h2smc": {"position_settling_time": 1.5, "position_rise_time": 0.7, "position_overshoot_pct": 0.18,
              "phi_settling_time": 2.5, "phi_rise_time": 0.09, "phi_min_deg": -0.9, "phi_max_deg": 0.4},
    "smc": {"position_settling_time": 15.0, "phi_settling_time": 15.0},  # Section IV text
}
