"""Where MuJoCo's warnings go. MuJoCo appends them to ``MUJOCO_LOG.TXT`` in the current folder
as well as printing them; a command must not leave that file behind (bad input writes
nothing), so the commands turn the file off (:func:`keep_off_disk`) — without importing
MuJoCo for it: ``--help`` loads no physics. The setting takes effect at once where MuJoCo is
loaded, else when :mod:`mip_mj.robot.plant` (through which every model is compiled) loads it."""

from __future__ import annotations

import sys

_off_disk = False


def keep_off_disk() -> None:
    """From now on, MuJoCo's warnings go to the console only (no ``MUJOCO_LOG.TXT``)."""
    global _off_disk
    _off_disk = True
    if "mujoco" in sys.modules:
        apply()


def apply() -> None:
    """Turn MuJoCo's log file off if :func:`keep_off_disk` asked for it (called once MuJoCo is loaded)."""
    if _off_disk:
        import mujoco

        config = mujoco.MjLogConfig.get()
        config.logto_file = False
        mujoco.MjLogConfig.set(config)
