"""The shipped scenarios (``scenarios/*.yaml``, package data ``mip_mj.scenarios``), found with
:mod:`importlib.resources` so that an editable install, a wheel and a source checkout all find
the same files."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def _folder() -> Path:
    return Path(str(resources.files("mip_mj.scenarios").joinpath("")))


def scenario_names() -> list[str]:
    """Names of the shipped scenarios (file stems), sorted."""
    return sorted(p.stem for p in _folder().glob("*.yaml"))


def scenario_path(name: str) -> Path | None:
    """The shipped scenario called ``name`` (``"disturbance"`` or ``"disturbance.yaml"``), or None."""
    stem = name.removesuffix(".yaml")
    p = _folder() / f"{stem}.yaml"
    return p if "/" not in stem and p.is_file() else None
