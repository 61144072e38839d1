"""The report's matplotlib figures (PNG, 150 dpi, conventions in :mod:`mip_mj.plotting`): the
MuJoCo robot's trajectories, with the same controller on the linear model (eq. 19) dashed
where given. Angles in degrees throughout (as Table 2), panels lettered as in the paper,
disturbance windows shaded."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mip_mj.plotting import letter, pyplot, robust_ylim, save, shade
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
    """The six states against time (paper Figs. 4 and 6), panels (a)–(f)."""
    fig, axes = pyplot().subplots(3, 2, figsize=(10, 7), sharex=True)
    for k, ax in enumerate(axes.flat):
        label, f, floor = STATE_AXES[k]
        series = [traj.state[:, k] * f]
        ax.plot(traj.t, series[0], color="C0", label="MuJoCo robot")
        if lin is not None:
            series.append(lin.x[:, k] * f)
            ax.plot(lin.t, series[1], "--", color="C1", label="linear model (eq. 19)")
        shade(ax, windows, label=k == 0)
        robust_ylim(ax, series, floor, label.split("[")[1].rstrip("]"))
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    letter(axes.flat)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    save(fig, path, title)


def control_figure(path: Path, title: str, traj: Trajectory, lin: LinearRun | None,
                   windows: Sequence[Window] = ()) -> None:
    """The applied wheel torques T1, T2 in N·m against time (paper Figs. 5 and 7), (a) and (b).
    The y axis follows the signal, not a one-sample spike at the step; a clipped peak is
    annotated with its value."""
    fig, axes = pyplot().subplots(2, 1, figsize=(10, 5), sharex=True)
    for i, ax in enumerate(axes):
        series = [traj.u[:, i]]
        ax.plot(traj.t, traj.u[:, i], color="C0", label="MuJoCo robot")
        if lin is not None:
            series.append(lin.u[:, i])
            ax.plot(lin.t, lin.u[:, i], "--", color="C1", label="linear model")
        shade(ax, windows, label=i == 0)
        robust_ylim(ax, series, TORQUE_FLOOR, "N·m", traj.t)
        ax.set_ylabel(f"T{i + 1} [N·m]")
        ax.grid(alpha=0.3)
    letter(axes)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[-1].set_xlabel("t [s]")
    save(fig, path, title)


def _styles(n: int) -> list[dict]:
    """``n`` distinct (colour, line style) pairs: 10 colours × 4 styles before any repeats."""
    colours = [f"C{i}" for i in range(10)]
    pairs = itertools.islice(((c, s) for s in ("-", "--", "-.", ":") for c in colours), n)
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
    styles = iter([{"lw": 2.0, "color": "k", "ls": "-"}, *_styles(len(runs) - 1)])
    for col, group in enumerate([up, fell][:cols]):
        ax_x, ax_phi = axes[0, col], axes[1, col]
        for label, tr in group:
            st = next(styles)
            ax_x.plot(tr.t, tr.state[:, 0], label=label, **st)
            ax_phi.plot(tr.t, np.degrees(tr.state[:, 4]), **st)
            if tr.status != "ok":
                for ax, y in ((ax_x, tr.state[-1, 0]), (ax_phi, np.degrees(tr.state[-1, 4]))):
                    ax.plot([tr.t[-1]], [y], "x", color=st["color"], ms=8, mew=2)
        if col == 0 and lin is not None:
            ax_x.plot(lin.t, lin.x[:, 0], "r--", lw=1.2, label="linear model (eq. 19)")
            ax_phi.plot(lin.t, np.degrees(lin.x[:, 4]), "r--", lw=1.2)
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
