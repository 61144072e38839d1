"""The sweep's PNG figures: histograms of settling time [s] and max |φ| [deg]
(``histograms.png``), and max |φ| over each varied parameter, successes and failures
(``success_over_parameters.png``), 150 dpi, units on every axis, integer episode counts.
Matplotlib is imported only when they are drawn."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mip_mj.plotting import DPI, letter, pyplot
from mip_mj.scenario import Sweep
from mip_mj.sweep.statistics import settle

#: Units of the Table 1 parameters a sweep varies (SI, as in mip_mj.robot.params).
PARAM_UNITS = {"M_b": "kg", "M_w": "kg", "h": "m", "R": "m", "l": "m", "I_x": "kg·m²", "I_z": "kg·m²",
               "I_a": "kg·m²", "I_y": "kg·m²", "g": "m/s²"}


def write_figures(rows: list[dict[str, Any]], sweep: Sweep, out: Path) -> list[Path]:
    """Draw the figures into ``out``; returns their paths."""
    from matplotlib.ticker import MaxNLocator

    plt = pyplot()
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    ts = [settle(r) for r in rows if settle(r) is not None]
    axes[0].hist(ts, bins=20, color="tab:blue")
    axes[0].set(xlabel="settling time (later of position, pendulum) [s]", ylabel="episodes",
                title=f"{len(rows) - len(ts)} never settled")
    phis = [r["max_abs_phi_deg"] for r in rows if r.get("max_abs_phi_deg") is not None]
    axes[1].hist(phis, bins=20, color="tab:orange")
    axes[1].set(xlabel="max |φ| [deg]", ylabel="episodes", title=f"{len(phis)} episodes")
    for ax in axes:
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    letter(axes)
    fig.tight_layout()
    paths.append(out / "histograms.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    names = [n for n in sweep.names if any(r.get(n) is not None for r in rows)]
    cols = 4
    fig, axes = plt.subplots(math.ceil(len(names) / cols), cols, figsize=(12, 2.6 * math.ceil(len(names) / cols)),
                             squeeze=False)
    ok = np.array([bool(r["success"]) for r in rows])
    phi = np.array([np.nan if r.get("max_abs_phi_deg") is None else r["max_abs_phi_deg"] for r in rows])
    for ax, name in zip(axes.flat, names, strict=False):
        v = np.array([np.nan if r.get(name) is None else r[name] for r in rows])
        ax.scatter(v[ok], phi[ok], s=8, c="tab:green", label="success")
        ax.scatter(v[~ok], phi[~ok], s=12, c="tab:red", marker="x", label="failure")
        ax.set(xlabel=f"{name} [{PARAM_UNITS[name]}]" if name in PARAM_UNITS else name, ylabel="max |φ| [deg]")
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 3))
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    letter(axes.flat[:len(names)])
    fig.tight_layout()
    paths.append(out / "success_over_parameters.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    return paths
