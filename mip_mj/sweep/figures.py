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
from mip_mj.sweep.statistics import percentile, settle

#: Units of the Table 1 parameters a sweep varies (SI, as in mip_mj.robot.params).
PARAM_UNITS = {"M_b": "kg", "M_w": "kg", "h": "m", "R": "m", "l": "m", "I_x": "kg·m²", "I_z": "kg·m²",
               "I_a": "kg·m²", "I_y": "kg·m²", "g": "m/s²"}


def write_figures(rows: list[dict[str, Any]], sweep: Sweep, out: Path) -> list[Path]:
    """Draw the figures into ``out``; returns their paths."""
    from matplotlib.ticker import MaxNLocator

    plt = pyplot()
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    ts = [settle(r) for r in rows if settle(r) is not None]
    phis = [r["max_abs_phi_deg"] for r in rows if r.get("max_abs_phi_deg") is not None]
    panels = ((axes[0], ts, "tab:blue", "settling time (later of position, pendulum) [s]",
               f"settling time: {len(ts)} of {len(rows)} episodes settled", sweep.max_p95_settling_time),
              (axes[1], phis, "tab:orange", "max |φ| [deg]", f"largest tilt: {len(phis)} episodes",
               sweep.max_p95_abs_phi_deg))
    for ax, values, colour, xlabel, title, limit in panels:
        ax.hist(values, bins=20, color=colour)
        ax.set(xlabel=xlabel, ylabel="episodes")
        ax.set_title(title, fontsize=9)
        if values:  # the sweep's threshold is on the 95th percentile: both drawn
            ax.axvline(percentile(values, 95), color="k", ls=":", lw=1.2, label="p95 of the episodes")
        if limit is not None:
            ax.axvline(limit, color="tab:red", ls="--", lw=1.2, label=f"threshold on the p95 ({limit:g})")
        if values or limit is not None:
            ax.legend(fontsize=7, loc="upper right")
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
