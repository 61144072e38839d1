"""The names of what the robot is and what acts on it: the paper's state vector (eq. 13), the
wheel torques and the disturbance channels, defined here once (the loop, the metrics, the
scenario schema, the MCAP and Rerun writers and the replay all use these)."""

from __future__ import annotations

#: The paper's state vector (eq. 13), in order: m, m/s, rad, rad/s, rad, rad/s.
STATE_NAMES = ("x", "x_dot", "psi", "psi_dot", "phi", "phi_dot")
#: Wheel torques after saturation (what acted), and as the controller commanded them, N·m.
TORQUE_NAMES = ("T1", "T2")
COMMAND_NAMES = ("T1_cmd", "T2_cmd")
#: What the disturbances apply: matched wheel torques (N·m), body torque (N·m) and force (N), world frame.
DISTURBANCE_NAMES = ("wheel_T1", "wheel_T2", "torque_x", "torque_y", "torque_z", "force_x", "force_y", "force_z")
WHEEL_TORQUE, BODY_TORQUE, BODY_FORCE = slice(0, 2), slice(2, 5), slice(5, 8)  # groups of DISTURBANCE_NAMES
#: The wheel bodies and hinge joints of models/mip.xml: T1 drives the right one (eq. 13's order).
WHEELS = ("right_wheel", "left_wheel")

#: Indices into the paper's state vector (eq. 13).
X, XDOT, PSI, PSIDOT, PHI, PHIDOT = range(6)
