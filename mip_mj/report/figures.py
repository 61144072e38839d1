"""The report's matplotlib figures (PNG, 90 dpi): the MuJoCo robot's trajectories, with
the same controller on the linear model (eq. 19) dashed where given."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mip_mj.report.runs import LinearRun
from mip_mj.trajectory import Trajectory

#: Axis labels of the paper state [x, ẋ, ψ, ψ̇, φ, φ̇] (eq. 13), with units.
STATE_LABELS = ("x [m]", "ẋ [m/s]", "ψ [rad]", "ψ̇ [rad/s]", "φ [rad]", "φ̇ [rad/s]")


def _plt() -> Any:
    """matplotlib.pyplot on the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path, title: str) -> None:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    _plt().close(fig)


def states_figure(path: Path, title: str, traj: Trajectory, lin: LinearRun | None) -> None:
    """The six states against time (paper Figs. 4 and 6)."""
    fig, axes = _plt().subplots(3, 2, figsize=(10, 7), sharex=True)
    for k, ax in enumerate(axes.flat):
        ax.plot(traj.t, traj.state[:, k], label="MuJoCo robot")
        if lin is not None:
            ax.plot(lin.t, lin.x[:, k], "--", label="linear model (eq. 19)")
        ax.set_ylabel(STATE_LABELS[k])
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    _save(fig, path, title)


def control_figure(path: Path, title: str, traj: Trajectory, lin: LinearRun | None) -> None:
    """The applied wheel torques T1, T2 in N·m against time (paper Figs. 5 and 7)."""
    fig, axes = _plt().subplots(2, 1, figsize=(10, 5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(traj.t, traj.u[:, i], label="MuJoCo robot")
        if lin is not None:
            ax.plot(lin.t, lin.u[:, i], "--", label="linear model")
        ax.set_ylabel(f"T{i + 1} [N·m]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    _save(fig, path, title)


def overlay_figure(path: Path, title: str, runs: list[tuple[str, Trajectory]], lin: LinearRun | None = None) -> None:
    """Position x [m] and tilt φ [deg] of several labelled runs, the first one bold
    (paper Figs. 8 and 9)."""
    fig, axes = _plt().subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for i, (label, tr) in enumerate(runs):
        style = {"lw": 2.0, "color": "k"} if i == 0 else {"lw": 0.8, "alpha": 0.7}
        axes[0].plot(tr.t, tr.state[:, 0], label=label, **style)
        axes[1].plot(tr.t, np.degrees(tr.state[:, 4]), **style)
    if lin is not None:
        axes[0].plot(lin.t, lin.x[:, 0], "r--", label="linear model")
        axes[1].plot(lin.t, np.degrees(lin.x[:, 4]), "r--")
    axes[0].set_ylabel("x [m]")
    axes[1].set_ylabel("φ [deg]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    _save(fig, path, title)
