"""The time series of a Rerun recording, taken chunk by chunk: which columns are plotted in
which view, which of their samples are sent, and each view's y range.

A view's columns that vary every sample (the state, the torques, the controller's internals)
are one entity, the view's own (``/plots/m`` holds x), sent at every sample: in an .rrd each
row of an entity costs ~28 B besides its values (row id, time, offset), so they share rows.
Columns that are piecewise constant by nature are entities below it, sent only where a value
changes, at the sample before each change, at the first and at the last
(:class:`ChangePoints`): each reference (``/plots/m/x_ref``) and each disturbance
(``/plots/N_m/wheel_T1``). The line through those points is the line through every sample,
exactly; a noisy disturbance simply keeps every sample. (The applied torques stay with the
commanded ones: as a stepwise entity of their own, pinned while saturated, they cost 29 B a
sample more on the unsaturated disturbance run, 236 against 207 B.) References and disturbances that stay zero
are left out: such an entity is withheld until its first nonzero sample, and its first sample
and the one before that change are sent then (:class:`SeriesStream`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mip_mj.trajectory import COMMAND_NAMES, DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES, Trajectory

LEGEND_ROW = 0.12  # of a view's data span: the row below the data that holds the disturbance bars
LEGEND_SHARE = 19 / 220  # a legend row's share of a plot's height (19 px rows in a ~220 px plot, 1800×1000 window)
TITLES = {"/plots/m": "position x [m]", "/plots/m_s": "velocity ẋ [m/s]", "/plots/rad": "angles φ, ψ [rad]",
          "/plots/rad_s": "rates φ̇, ψ̇ [rad/s]", "/plots/N_m": "torques [N·m]", "/plots/N": "disturbance forces [N]",
          "/plots/controller": "controller internals (u_eq, u_sw [N·m]; s; γ [N·m])"}


@dataclass(frozen=True)
class Entity:
    """Columns plotted together in one view, with one time column: their names (the legend
    entries) and where they come from."""

    view: str
    names: tuple[str, ...]
    sources: tuple[tuple[str, int], ...]  # per name: (Trajectory array, its column there)
    stepwise: bool = False  # sent only where a value changes (else every sample)
    always: bool = True  # False: left out while it is all zero (references, disturbances)
    sub: str = ""  # its name below the view ("": the view's own entity)

    @property
    def path(self) -> str:
        return f"{self.view}/{self.sub}" if self.sub else self.view


def _steps(view: str, field: str, i: int, name: str) -> Entity:
    """A reference or disturbance column: piecewise constant, left out while zero."""
    return Entity(view, (name,), ((field, i),), stepwise=True, always=False, sub=name)


def entities(signal_names: tuple[str, ...]) -> list[Entity]:
    """Every entity a recording may plot, view by view (the controller's signals last)."""
    out = []
    for view, idx in (("/plots/m", (0,)), ("/plots/m_s", (1,)), ("/plots/rad", (4, 2)), ("/plots/rad_s", (5, 3))):
        out.append(Entity(view, tuple(STATE_NAMES[i] for i in idx), tuple(("state", i) for i in idx)))
        out += [_steps(view, "reference", i, f"{STATE_NAMES[i]}_ref") for i in idx]
    out.append(Entity("/plots/N_m", (*TORQUE_NAMES, *COMMAND_NAMES), (("u", 0), ("u", 1), ("u_cmd", 0), ("u_cmd", 1))))
    out += [_steps("/plots/N_m" if i < 5 else "/plots/N", "disturbance", i, k) for i, k in enumerate(DISTURBANCE_NAMES)]
    if signal_names:
        sources = tuple(("signals", i) for i in range(len(signal_names)))
        out.append(Entity("/plots/controller", tuple(signal_names), sources))
    return out


class ChangePoints:
    """Of a stream of samples of k columns, pushed chunk by chunk, the samples to keep: the
    first, the last, every one where a value differs from the sample before, and the sample
    before each of those. A chunk's last sample is decided with the next chunk (or
    :meth:`finish`), so what is kept does not depend on where the chunks are cut."""

    def __init__(self) -> None:
        self.last_t = 0.0
        self.last_v: np.ndarray | None = None  # the last sample pushed, (k,)
        self.last_kept = False  # whether it has been kept already

    def push(self, t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Samples at times ``t`` (m,) with values ``v`` (m, k): the (times, rows) kept, possibly
        with the previous chunk's last sample first."""
        if len(t) == 0:
            return t, v
        first = self.last_v is None
        if not first:
            t = np.concatenate([[self.last_t], t])
            v = np.vstack([self.last_v, v])
        change = np.any(v[1:] != v[:-1], axis=1)  # row i + 1 differs from row i (NaN always does)
        keep = np.zeros(len(t), dtype=bool)
        keep[1:] |= change
        keep[:-1] |= change
        keep[0] = True if first else keep[0] and not self.last_kept
        self.last_t, self.last_v, self.last_kept = float(t[-1]), v[-1].copy(), bool(keep[-1])
        return t[keep], v[keep]

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """The last sample when it has not been kept yet."""
        if self.last_v is None or self.last_kept:
            return np.zeros(0), np.zeros((0, 0 if self.last_v is None else len(self.last_v)))
        self.last_kept = True
        return np.array([self.last_t]), self.last_v[None, :]


@dataclass
class UnitView:
    """One time-series view: entity path, title (with the unit), its column names and the
    finite range of their data."""

    path: str
    title: str
    names: list[str]
    lo: float = np.inf
    hi: float = -np.inf

    @property
    def band(self) -> float:
        """Free space above the data, in data spans, for the legend (its entries + the bars' entry)."""
        share = min(0.7, LEGEND_SHARE * (len(self.names) + 1.5))  # of the plot's height
        return share * (1 + 1.5 * LEGEND_ROW) / (1 - share)

    def _span(self) -> tuple[float, float, float]:
        lo, hi = (self.lo, self.hi) if self.lo <= self.hi else (0.0, 1.0)
        return lo, hi, max(hi - lo, 1e-6 * max(abs(lo), abs(hi)), 1e-9)

    def y_range(self) -> tuple[float, float]:
        """The data, a row below it for the disturbance bars, the legend's band above it."""
        lo, hi, span = self._span()
        return lo - 1.5 * LEGEND_ROW * span, hi + self.band * span

    def bar_level(self) -> float:
        """Where the disturbance bars go: the row below the data."""
        lo, _hi, span = self._span()
        return lo - 0.75 * LEGEND_ROW * span


class SeriesStream:
    """The entities of one episode, chunk by chunk: what to send of each (:meth:`push`,
    :meth:`finish`) and, at the end, the views with their data ranges (:meth:`views`)."""

    def __init__(self, signal_names: tuple[str, ...]) -> None:
        self.entities = entities(signal_names)
        self.points = [ChangePoints() if e.stepwise else None for e in self.entities]
        self.active = [e.always for e in self.entities]
        self.withheld: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in self.entities]
        self.lo = [np.full(len(e.names), np.inf) for e in self.entities]
        self.hi = [np.full(len(e.names), -np.inf) for e in self.entities]

    def push(self, chunk: Trajectory) -> list[tuple[Entity, np.ndarray, np.ndarray]]:
        """(entity, times [s], values (m, k)) to send for ``chunk``, active entities only."""
        out, t = [], chunk.t[: chunk.n]
        for j, e in enumerate(self.entities):
            block = np.column_stack([getattr(chunk, f)[: chunk.n, i] for f, i in e.sources])
            finite = np.isfinite(block)
            self.lo[j] = np.minimum(self.lo[j], np.where(finite, block, np.inf).min(axis=0, initial=np.inf))
            self.hi[j] = np.maximum(self.hi[j], np.where(finite, block, -np.inf).max(axis=0, initial=-np.inf))
            tk, vk = self.points[j].push(t, block) if e.stepwise else (t, block)
            if not self.active[j]:
                if not np.any(block != 0):
                    if len(tk):
                        self.withheld[j].append((tk, vk))
                    continue
                self.active[j] = True  # its first nonzero chunk: what was withheld (zeros) goes first
                tk = np.concatenate([*(w[0] for w in self.withheld[j]), tk])
                vk = np.concatenate([*(w[1] for w in self.withheld[j]), vk])
                self.withheld[j] = []
            if len(tk):
                out.append((e, tk, vk))
        return out

    def finish(self) -> list[tuple[Entity, np.ndarray, np.ndarray]]:
        """The last samples not sent yet, active entities only."""
        out = []
        for e, a, points in zip(self.entities, self.active, self.points, strict=True):
            if a and points is not None:
                t, v = points.finish()
                if len(t):
                    out.append((e, t, v))
        return out

    def views(self) -> list[UnitView]:
        """The views with at least one active entity, with the range of their active columns."""
        out: dict[str, UnitView] = {}
        for e, a, lo, hi in zip(self.entities, self.active, self.lo, self.hi, strict=True):
            if not a:
                continue
            v = out.setdefault(e.view, UnitView(e.view, TITLES[e.view], []))
            v.names += e.names
            v.lo, v.hi = min(v.lo, float(lo.min(initial=np.inf))), max(v.hi, float(hi.max(initial=-np.inf)))
        return list(out.values())
