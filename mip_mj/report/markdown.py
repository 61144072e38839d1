"""The pieces of ``report.md``: a section (its lines and numbers), tables, poles."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class Section:
    """One section of the report: its markdown ``lines`` and the ``numbers`` it computed,
    keyed as in the dict :func:`mip_mj.report.build` returns (e.g. ``{"K": ...}``)."""

    lines: list[str]
    numbers: dict[str, Any] = field(default_factory=dict)


def md_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub-markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def fmt_pole(z: complex) -> str:
    """A pole (1/s) to 3 decimals: ``-1.000`` or ``-2.273 + 1.784i``."""
    z = complex(z)
    return f"{z.real:.3f}" if abs(z.imag) < 1e-9 else f"{z.real:.3f} {'+' if z.imag > 0 else '−'} {abs(z.imag):.3f}i"
