"""Foxglove layout shipped with mip-mj: ``mip_layout.json`` (a 3D panel following the
chassis, plots of x, φ, the wheel torques and the sliding variable). Its path:
``python -c "import mip_mj.foxglove as f; print(f.LAYOUT)"``."""

from importlib.resources import files

LAYOUT = files(__name__) / "mip_layout.json"
