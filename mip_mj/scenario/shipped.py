"""The shipped scenarios (``scenarios/*.yaml``, package data ``mip_mj.scenarios``), found with
:mod:`importlib.resources` so that an editable install, a wheel and a source checkout all find
the same files."""

from __future__ import annotations

import argparse
from importlib import resources
from pathlib import Path
from typing import Any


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


def describe_shipped() -> str:
    """One line per shipped scenario: its name and its ``description`` (read from the YAML
    alone: ``--list`` validates nothing and loads no physics; the tests validate every one)."""
    import yaml

    lines = []
    for name in scenario_names():
        text = scenario_path(name).read_text(encoding="utf-8")
        lines.append(f"{name:14s} {(yaml.safe_load(text) or {}).get('description', '')}")
    return "\n".join(lines)


class ListShipped(argparse.Action):
    """``--list``: print the shipped scenarios and exit (before the scenario is required)."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="list the shipped scenarios and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> None:
        print(describe_shipped())
        parser.exit(0)
