"""The MuJoCo robot: compile ``models/mip.xml`` with a parameter set, and map between
MuJoCo's state and the paper's state ``[x, ẋ, ψ, ψ̇, φ, φ̇]`` (eq. 13).

Paper state (SI, radians): x is the axle centre's position along the heading (its world
position projected on the horizontal heading direction), ẋ its velocity along the
heading, ψ the yaw (counter-clockwise seen from above), φ the body pitch (positive leans
forward), ψ̇ and φ̇ their rates: ψ̇ the world-vertical component of the body's angular
velocity, φ̇ its component along the axle.
"""

from __future__ import annotations

import functools
import math
import os
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from mip_mj.robot import mujoco_log
from mip_mj.robot.params import NOMINAL, MipParams
from mip_mj.robot.plant_kernel import read_state

mujoco_log.apply()  # a command's MuJoCo writes no MUJOCO_LOG.TXT

#: models/mip.xml, shipped inside the package as ``mip_mj.models`` (an editable install, a wheel
#: and a source checkout find the same file).
MODEL_PATH = Path(str(resources.files("mip_mj.models").joinpath("mip.xml")))



@functools.lru_cache(maxsize=8)
def _parsed(path: str, mtime_ns: int, size: int) -> mujoco.MjSpec:
    """The XML at ``path`` parsed once per version of the file (its mtime and size)."""
    return mujoco.MjSpec.from_file(path)


def model_spec(params: MipParams = NOMINAL, path: str | Path = MODEL_PATH) -> mujoco.MjSpec:
    """The robot's MJCF, with every Table 1 quantity set from a parameter set.

    Parameters
    ----------
    params : MipParams
        Masses (kg), lengths (m), inertias (kg·m²) and g (m/s²); Table 1 by default.
    path : str or pathlib.Path
        The MJCF (``models/mip.xml``, shipped in the package, by default).

    Returns
    -------
    mujoco.MjSpec
        A fresh spec (a copy of the file parsed once), ready to change and compile.
    """
    # A copy of the parsed file: a sweep compiles one per episode, and parsing the XML costs
    # more than the copy; it compiles and writes (to_xml) exactly as a fresh parse.
    st = os.stat(path)
    version = (str(path), st.st_mtime_ns, st.st_size)
    spec = _parsed(*version).copy()
    p = params
    spec.option.gravity = [0.0, 0.0, -p.g]

    chassis = spec.body("chassis")
    chassis.pos = [0.0, 0.0, p.R]  # axle centre starts at wheel-radius height
    chassis.explicitinertial = True  # MjSpec ignores mass/inertia without it
    chassis.mass = p.M_b
    chassis.ipos = [0.0, 0.0, p.h]
    chassis.iquat = [1.0, 0.0, 0.0, 0.0]
    chassis.inertia = [p.roll_inertia, p.I_x, p.I_z]  # body axes: roll x, pitch y, yaw z

    for name, side in (("right_wheel", -1.0), ("left_wheel", 1.0)):
        wheel = spec.body(name)
        wheel.pos = [0.0, side * p.l, 0.0]
        wheel.explicitinertial = True
        wheel.mass = p.M_w
        wheel.ipos = [0.0, 0.0, 0.0]
        wheel.iquat = [1.0, 0.0, 0.0, 0.0]
        wheel.inertia = [p.I_a / 2, p.I_a, p.I_a / 2]  # thin disc about a diameter
        for geom in (spec.geom(name), spec.geom(name.replace("wheel", "tyre"))):
            geom.size = [p.R, geom.size[1], 0.0]

    axle = spec.geom("axle")
    axle.size = [axle.size[0], p.l, 0.0]
    box = spec.geom("chassis_box")
    box.pos = [0.0, 0.0, p.h]
    box.size = [box.size[0], box.size[1], 0.9 * p.h]

    key = spec.key("upright")
    qpos = [key.qpos[i] for i in range(len(key.qpos))]  # list(key.qpos) takes ~90 µs, indexing ~2
    qpos[2] = p.R
    key.qpos = qpos
    return spec


def compile_model(
    params: MipParams = NOMINAL, path: str | Path = MODEL_PATH, timestep: float | None = None
) -> mujoco.MjModel:
    """Compile the robot for ``params``; ``timestep`` (s) overrides the XML's."""
    spec = model_spec(params, path)
    if timestep is not None:
        spec.option.timestep = timestep
    return spec.compile()


class StateMap:
    """Reads the paper's state from an ``MjData`` and writes an initial state into one.

    Works on any model compiled from ``models/mip.xml`` (free-jointed chassis first, then
    the right and left wheel hinges).
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.radius = float(model.geom_size[model.geom("right_wheel").id, 0])
        self.half_track = float(model.body_pos[model.body("left_wheel").id, 1])
        self._qadr_r = int(model.jnt_qposadr[model.joint("right_wheel").id])
        self._qadr_l = int(model.jnt_qposadr[model.joint("left_wheel").id])
        self._vadr_r = int(model.jnt_dofadr[model.joint("right_wheel").id])
        self._vadr_l = int(model.jnt_dofadr[model.joint("left_wheel").id])

    def read(self, data: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """Write the paper's 6-state of ``data`` into ``out`` (shape (6,)) and return it
        (compiled: :func:`mip_mj.robot.plant_kernel.read_state`, as the compiled loop reads it)."""
        read_state(data.qpos, data.qvel, out)
        return out

    def write(self, data: mujoco.MjData, state: np.ndarray) -> None:
        """Set ``data`` to the paper state ``state`` with the wheels on the floor and
        rolling without slip; wheel angles are zero. Calls ``mj_forward``."""
        x, xd, psi, psid, phi, phid = (float(v) for v in state)
        c, s = math.cos(psi), math.sin(psi)
        mujoco.mj_resetData(self.model, data)
        data.qpos[0:3] = [x * c, x * s, self.radius]
        quat = np.zeros(4)
        # Yaw about world z, then pitch about the body's y (the axle).
        qyaw = np.array([math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)])
        qpitch = np.array([math.cos(phi / 2), 0.0, math.sin(phi / 2), 0.0])
        mujoco.mju_mulQuat(quat, qyaw, qpitch)
        data.qpos[3:7] = quat
        data.qvel[0:3] = [xd * c, xd * s, 0.0]
        w_world = np.array([0.0, 0.0, psid]) + phid * np.array([-s, c, 0.0])
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        data.qvel[3:6] = rot.reshape(3, 3).T @ w_world
        # Rolling: wheel absolute spin = speed of its contact / R = pitch rate + hinge rate.
        vr = xd + self.half_track * psid  # right wheel (-y) is ahead when turning left
        vl = xd - self.half_track * psid
        data.qvel[self._vadr_r] = vr / self.radius - phid
        data.qvel[self._vadr_l] = vl / self.radius - phid
        mujoco.mj_forward(self.model, data)
