"""Offscreen frames of the robot for ``render_mode="rgb_array"``.

MuJoCo renders offscreen through EGL (a GPU, or Mesa's) or OSMesa, picked by the
``MUJOCO_GL`` environment variable before ``mujoco`` is first imported. Neither is a
dependency of this project: where no context can be made, :meth:`Renderer.frame` raises a
RuntimeError that says so and what to install.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np


class Renderer:
    """Frames (height, width, 3) uint8 from a camera that tracks the chassis, 1.5 m away."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self._model: mujoco.MjModel | None = None
        self._renderer: mujoco.Renderer | None = None
        self._data: mujoco.MjData | None = None
        self._camera = mujoco.MjvCamera()

    def _open(self, model: mujoco.MjModel) -> None:
        self.close()
        try:
            self._renderer = mujoco.Renderer(model, self.height, self.width)
        except Exception as e:  # no display, no EGL/OSMesa library, a framebuffer too small
            backend = os.environ.get("MUJOCO_GL", "(unset: glfw, which needs a display)")
            raise RuntimeError(
                f"render_mode='rgb_array': MuJoCo cannot render offscreen here (MUJOCO_GL={backend}): "
                f"{type(e).__name__}: {e}. Set MUJOCO_GL=egl (a GPU or libegl-mesa0) or MUJOCO_GL=osmesa "
                "(apt-get install libosmesa6) before importing mujoco") from None
        self._model, self._data = model, mujoco.MjData(model)
        cam = self._camera
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
        cam.distance, cam.azimuth, cam.elevation = 1.5, 90.0, -15.0

    def frame(self, model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
        """The robot posed at ``qpos`` (the episode's recorded sample)."""
        if model is not self._model:
            self._open(model)
        data = self._data
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        self._renderer.update_scene(data, self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = self._model = self._data = None
