"""The report's matplotlib figures (PNG, 150 dpi, conventions in :mod:`mip_mj.plotting`): the
MuJoCo robot's trajectories (black), with the same controller on the linear model (eq. 19,
red, dashed) where given. Angles in degrees throughout (as Table 2), panels lettered as in the paper,
disturbance windows shaded."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mip_mj.plotting import LINEAR, ROBOT, RUN_COLOURS, bulk_limits, letter, pyplot, robust_ylim, save, shade
from mip_mj.report.runs import LinearRun
from mip_mj.scenario.windows import Window
from mip_mj.sim.trajectory import Status, Trajectory

#: The paper state [x, ẋ, ψ, ψ̇, φ, φ̇] (eq. 13) as drawn: label, factor from SI, smallest half range.
DEG = float(np.degrees(1.0))
STATE_AXES = (("x [m]", 1.0, 0.01), ("ẋ [m/s]", 1.0, 0.01), ("ψ [deg]", DEG, 0.5), ("ψ̇ [deg/s]", DEG, 0.5),
              ("φ [deg]", DEG, 0.5), ("φ̇ [deg/s]", DEG, 1.0))
TORQUE_FLOOR = 0.01  # N·m, smallest half range of a torque axis


def states_figure(path: Path, title: str, traj: Trajectory, lin: LinearRun | None,
                  windows: Sequence[Window] = ()) -> None:
    """The six states against time (paper Figs. 4 and 6), panels (a)–(f). Where the linear model
    is drawn, the two curves often cover each other: each panel says by how much they differ."""
    fig, axes = pyplot().subplots(3, 2, figsize=(10, 7), sharex=True)
    for k, ax in enumerate(axes.flat):
        label, f, floor = STATE_AXES[k]
        series = [traj.state[:, k] * f]
        ax.plot(traj.t, series[0], label="MuJoCo robot", **ROBOT)
        if lin is not None:
            series.append(lin.x[:, k] * f)
            ax.plot(lin.t, series[1], label="linear model (eq. 19)", **LINEAR)
            differ(ax, traj.t, series[0], lin.t, series[1], label.split("[")[1].rstrip("]"))
        shade(ax, windows, label=k == 0)
        robust_ylim(ax, series, floor, label.split("[")[1].rstrip("]"))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    letter(axes.flat)
    axes[0, 0].legend(fontsize=8, loc="upper left")  # the lower right holds the gap's line
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    save(fig, path, title)


def differ(ax: Any, t: np.ndarray, y: np.ndarray, t_lin: np.ndarray, y_lin: np.ndarray, unit: str) -> float:
    """Write in the panel the largest |MuJoCo − linear| (the linear curve interpolated onto ``t``),
    so that a curve hidden under the other still says where it is; returns that difference."""
    gap = float(np.max(np.abs(y - np.interp(t, t_lin, y_lin)))) if len(t) else 0.0
    ax.text(0.99, 0.03, f"max |MuJoCo − linear| = {gap:.2g} {unit}", transform=ax.transAxes, ha="right",
            va="bottom", fontsize=7, color=LINEAR["color"])
    return gap


def control_figure(path: Path, title: str, traj: Trajectory, lin: LinearRun | None,
                   windows: Sequence[Window] = ()) -> None:
    """The applied wheel torques T1, T2 in N·m against time (paper Figs. 5 and 7), (a) and (b),
    on one y range that holds every sample (the step's kick included); an inset of each panel
    zooms on the bulk of the signal after it."""
    fig, axes = pyplot().subplots(2, 1, figsize=(10, 5), sharex=True, sharey=True)
    for i, ax in enumerate(axes):
        series = [traj.u[:, i]]
        if lin is not None:
            series.append(lin.u[:, i])
        inset = ax.inset_axes([0.47, 0.2, 0.5, 0.52])
        for a in (ax, inset):
            a.plot(traj.t, traj.u[:, i], label="MuJoCo robot", **ROBOT)
            if lin is not None:
                a.plot(lin.t, lin.u[:, i], label="linear model", **LINEAR)
            shade(a, windows, label=a is ax and i == 0)
            a.grid(alpha=0.3)
        limits = bulk_limits(series, TORQUE_FLOOR)
        if limits is not None:
            inset.set_ylim(*limits)
        inset.tick_params(labelsize=6)
        inset.set_title("the bulk, zoomed [N·m]", fontsize=7)
        ax.set_ylabel(f"T{i + 1} [N·m]")
    letter(axes)
    axes[0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, 0.98))
    axes[-1].set_xlabel("t [s]")
    save(fig, path, title)


def _styles(n: int) -> list[dict]:
    """``n`` distinct (colour, line style) pairs from :data:`mip_mj.plotting.RUN_COLOURS` (never
    the robot's black nor the linear model's red), every colour before any style repeats."""
    pairs = itertools.islice(((c, s) for s in ("-", "--", "-.", ":") for c in RUN_COLOURS), n)
    return [{"color": c, "ls": s, "lw": 1.0} for c, s in pairs]


def overlay_figure(path: Path, title: str, runs: list[tuple[str, Trajectory]], lin: LinearRun | None = None,
                   windows: Sequence[Window] = ()) -> None:
    """Position x [m] and tilt φ [deg] of several labelled runs, the first one bold black
    (paper Figs. 8 and 9), each other run its own colour and line style. Runs that fell are
    drawn apart, in their own panels on the right, with × where they fell."""
    up = [(lbl, tr) for lbl, tr in runs if tr.status == Status.OK]
    fell = [(lbl, tr) for lbl, tr in runs if tr.status != Status.OK]
    cols = 2 if fell else 1
    fig, axes = pyplot().subplots(2, cols, figsize=(11 if fell else 10, 6.5), sharex=True, squeeze=False,
                                  gridspec_kw={"width_ratios": [2, 1]} if fell else None)
    styles = iter([{**ROBOT, "lw": 2.0}, *_styles(len(runs) - 1)])
    for col, group in enumerate([up, fell][:cols]):
        ax_x, ax_phi = axes[0, col], axes[1, col]
        for label, tr in group:
            st = next(styles)
            ax_x.plot(tr.t, tr.state[:, 0], label=label, **st)
            ax_phi.plot(tr.t, np.degrees(tr.state[:, 4]), **st)
            if tr.status != Status.OK:
                for ax, y in ((ax_x, tr.state[-1, 0]), (ax_phi, np.degrees(tr.state[-1, 4]))):
                    ax.plot([tr.t[-1]], [y], "x", color=st["color"], ms=8, mew=2)
        if col == 0 and lin is not None:
            ax_x.plot(lin.t, lin.x[:, 0], label="linear model (eq. 19)", **LINEAR)
            ax_phi.plot(lin.t, np.degrees(lin.x[:, 4]), **LINEAR)
        for ax in (ax_x, ax_phi):
            shade(ax, windows)
            ax.grid(alpha=0.3)
        ax_x.set_ylabel("x [m]")
        ax_phi.set(ylabel="φ [deg]", xlabel="t [s]")
        phis = [np.degrees(tr.state[:, 4]) for _, tr in group]
        if col == 0 and phis:
            robust_ylim(ax_phi, phis, 0.5, "deg")
    if fell:
        axes[0, 0].set_title("stayed up", fontsize=9)
        axes[0, 1].set_title("fell (× where the fall was detected)", fontsize=9)
    letter([axes[0, 0], axes[1, 0], *(axes[:, 1] if fell else [])])
    handles, labels = [], []
    for ax in axes[0]:
        h, lab = ax.get_legend_handles_labels()
        handles, labels = handles + h, labels + lab
    if windows:
        handles.append(pyplot().Rectangle((0, 0), 1, 1, color="0.85"))
        labels.append("disturbance window")
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=7, frameon=False)
    save(fig, path, title, rect=(0, 0.02 + 0.03 * ((len(labels) + 3) // 4), 1, 1))
