"""The paper state ``[x, ẋ, ψ, ψ̇, φ, φ̇]`` (eq. 13) from MuJoCo's qpos/qvel, compiled (numba).

One function, called by :meth:`mip_mj.robot.plant.StateMap.read` (the Python loop) and by the
compiled episode loop, so both read bit-identical states. Frames as in :mod:`mip_mj.robot.plant`.
"""

from __future__ import annotations

import math

from mip_mj.numba_cache import cached_njit


@cached_njit(inline="always")
def read_state(qpos, qvel, out):
    """Write the paper state of the free-jointed chassis (qpos[0:7], qvel[0:6]) into ``out``."""
    px, py, qw, qx, qy, qz = qpos[0], qpos[1], qpos[3], qpos[4], qpos[5], qpos[6]
    vx, vy, w0, w1, w2 = qvel[0], qvel[1], qvel[3], qvel[4], qvel[5]
    # Body rotation matrix entries from the (unit) quaternion, body→world.
    r00, r10 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz)
    r01, r11, r21 = 2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qw * qx)
    r02, r12, r22 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)
    r20 = 2 * (qx * qz - qw * qy)
    # Heading: the body's forward axis projected on the floor.
    n = math.hypot(r00, r10)
    fx, fy = r00 / n, r10 / n
    # World angular velocity = R @ local angular velocity (free joint: local frame).
    wx = r00 * w0 + r01 * w1 + r02 * w2
    wy = r10 * w0 + r11 * w1 + r12 * w2
    wz = r20 * w0 + r21 * w1 + r22 * w2
    out[0] = px * fx + py * fy  # x along the heading
    out[1] = vx * fx + vy * fy  # ẋ
    out[2] = math.atan2(fy, fx)  # ψ
    out[3] = wz  # ψ̇: about the world vertical
    out[4] = math.atan2(r02 * fx + r12 * fy, r22)  # φ: body up axis tilted towards the heading
    out[5] = -fy * wx + fx * wy  # φ̇: about the axle direction (−fy, fx, 0)
