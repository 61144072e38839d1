"""Conventions the report's and the sweep's figures share: the file-only Agg backend, 150 dpi,
panel letters (a), (b), ... as in the paper, shaded disturbance windows, and y limits that
ignore rounding noise and one-sample spikes (which are then annotated, not hidden)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mip_mj.scenario.windows import Window

DPI = 150
LETTERS = "abcdefghijklmnop"
#: One meaning per colour in every figure: the MuJoCo robot of the figure's own run (or the
#: first, featured run of an overlay) is black, the linear model (eq. 19) red and dashed; other
#: runs take :data:`RUN_COLOURS`, which leave both out.
ROBOT = {"color": "k", "lw": 1.6, "ls": "-"}
LINEAR = {"color": "tab:red", "lw": 1.2, "ls": "--"}
RUN_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:gray",
               "tab:olive", "tab:cyan")


def pyplot() -> Any:
    """matplotlib.pyplot on the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Any, path: Path, title: str | None = None, rect: tuple[float, ...] = (0, 0, 1, 1)) -> None:
    """Title, tight layout (within ``rect``, figure fractions), write at :data:`DPI`, close."""
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=DPI)
    pyplot().close(fig)


def letter(axes: Iterable[Any]) -> None:
    """Panel letters (a), (b), ... in each axes' top-left corner, outside the data area."""
    for ax, ch in zip(axes, LETTERS, strict=False):
        ax.set_title(f"({ch})", loc="left", fontsize=9, fontweight="bold")


def shade(ax: Any, windows: Sequence[Window], label: bool = False) -> None:
    """Shade each disturbance window (a thin line for an impulse)."""
    for i, w in enumerate(windows):
        kw = {"label": "disturbance" if label and i == 0 else None, "zorder": 0}
        if w.end > w.start:
            ax.axvspan(w.start, w.end, color="0.85", **kw)
        else:
            ax.axvline(w.start, color="0.6", lw=2, **kw)


def bulk_limits(series: Sequence[np.ndarray], floor: float) -> tuple[float, float] | None:
    """Y limits around the bulk of ``series`` (0.1–99.9 percentiles, so a one-sample spike
    does not set the scale), never narrower than ±``floor`` around the middle; None if empty."""
    v = np.concatenate([np.asarray(s, float).ravel() for s in series])
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    lo, hi = np.percentile(v, [0.1, 99.9])
    span = hi - lo
    lo = v.min() if v.min() >= lo - 0.5 * span else lo  # extremes near the bulk are data, not spikes
    hi = v.max() if v.max() <= hi + 0.5 * span else hi
    mid, half = (lo + hi) / 2, max((hi - lo) / 2 * 1.1, floor)
    return mid - half, mid + half


def robust_ylim(ax: Any, series: Sequence[np.ndarray], floor: float, unit: str, t: np.ndarray | None = None) -> None:
    """Y limits around the bulk of ``series`` (:func:`bulk_limits`: rounding noise stays flat);
    with ``t``, a clipped peak is annotated with its value and time."""
    limits = bulk_limits(series, floor)
    if limits is None:
        return
    ax.set_ylim(*limits)
    mid, half = (limits[0] + limits[1]) / 2, (limits[1] - limits[0]) / 2
    if t is None:
        return
    for s in series:
        s = np.asarray(s, float)
        k = int(np.nanargmax(np.abs(s)))
        if not mid - half <= s[k] <= mid + half:
            edge = mid + half if s[k] > mid else mid - half
            ax.annotate(f"peak {s[k]:.3g} {unit} at t = {t[k]:.3f} s (clipped)", xy=(t[k], edge),
                        xytext=(0.45, 0.75 if s[k] < mid else 0.25), textcoords="axes fraction", fontsize=7,
                        va="center", bbox={"fc": "white", "ec": "0.6", "lw": 0.5, "alpha": 0.9},
                        arrowprops={"arrowstyle": "->", "lw": 0.6})
            ax.plot([t[k]], [edge], marker="^" if s[k] > mid else "v", color="C3", ms=5, clip_on=False)
            return
