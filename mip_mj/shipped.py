"""What the package ships as data: the robot (``models/mip.xml``) and the scenarios
(``scenarios/*.yaml``), found with :mod:`importlib.resources` so that an editable install,
a wheel and a source checkout all find the same files."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def _folder(package: str) -> Path:
    return Path(str(resources.files(package).joinpath("")))


def model_path() -> Path:
    """The robot's MJCF, ``models/mip.xml``."""
    return _folder("mip_mj.models") / "mip.xml"


def scenario_names() -> list[str]:
    """Names of the shipped scenarios (file stems), sorted."""
    return sorted(p.stem for p in _folder("mip_mj.scenarios").glob("*.yaml"))


def scenario_path(name: str) -> Path | None:
    """The shipped scenario called ``name`` (``"disturbance"`` or ``"disturbance.yaml"``), or None."""
    stem = name.removesuffix(".yaml")
    p = _folder("mip_mj.scenarios") / f"{stem}.yaml"
    return p if "/" not in stem and p.is_file() else None
