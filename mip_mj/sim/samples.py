"""Where an episode's loop writes its samples, as much of them as the episode keeps.

A :class:`~mip_mj.sim.trajectory.Trajectory` is a record of ``n`` samples. While an episode
runs, its arrays are laid out as its :class:`Keep` says: every sample of every array
(``ALL``); or t, the state and u for every sample and the other arrays for one chunk of
samples that rolls along (``STREAMED``: a run with its logs, whose memory stays bounded); or
t, state, u, and what the loop reads back (the measured state, the reference) for every
sample, with the arrays only a log reads one row, overwritten every sample (``VERDICT``: a
sweep's episodes, whose verdict reads t, state and u). :class:`Samples` holds that layout and
hands out Trajectories: a chunk for a log sink, and the result.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from mip_mj.robot.state import DISTURBANCE_NAMES
from mip_mj.sim.trajectory import ARRAY_FIELDS, RECORD_FIELDS, Trajectory

#: What every episode keeps for all its samples (the metrics, the verdict and the summary read
#: only these: 72 B per sample).
KEPT_FIELDS = ("t", "state", "u")
#: The rest: a streamed episode holds them for one chunk.
WINDOW_FIELDS = tuple(k for k in ARRAY_FIELDS if k not in KEPT_FIELDS)
#: The window fields the loop writes and never reads back from an earlier sample: a
#: verdict-only episode holds one row of each, overwritten.
LOG_ONLY_FIELDS = ("u_cmd", "disturbance", "signals", "qpos")


class Keep(StrEnum):
    """What an episode keeps of its samples (see the module docstring)."""

    ALL = "all"
    STREAMED = "streamed"
    VERDICT = "verdict"


@dataclass
class Samples:
    """An episode's arrays (``traj``, laid out as ``keep`` says) and where its window stands.

    ``rows``: rows of the :data:`WINDOW_FIELDS` (every sample, unless streamed); ``log_rows``:
    rows of the :data:`LOG_ONLY_FIELDS` (1 when ``VERDICT``); ``w0``: the sample in row 0 of
    the window fields (0 unless streamed). Sample k of a window field is row :meth:`row`,
    of a log-only field row :meth:`log_row`."""

    traj: Trajectory
    keep: Keep
    rows: int
    log_rows: int
    w0: int = 0

    @classmethod
    def allocate(cls, n: int, nq: int, keep: Keep, window: int | None = None, **fields) -> Samples:
        """Zeroed arrays for ``n`` samples (``nq``: the model's generalized positions);
        ``window``: the rows a ``STREAMED`` episode holds (one chunk)."""
        if keep is Keep.STREAMED and window is None:
            raise ValueError("a streamed episode needs its window (the samples of one chunk)")
        if keep is Keep.STREAMED and window >= n:
            keep = Keep.ALL  # one chunk holds the whole episode
        rows = max(1, int(window)) if keep is Keep.STREAMED else n
        log_rows = 1 if keep is Keep.VERDICT else rows
        z = np.zeros
        traj = Trajectory(t=z(n), state=z((n, 6)), measured=z((rows, 6)), reference=z((rows, 6)),
                          u_cmd=z((log_rows, 2)), u=z((n, 2)), disturbance=z((log_rows, len(DISTURBANCE_NAMES))),
                          signals=z((log_rows, 0)), qpos=z((log_rows, nq)), signal_names=(), **fields)
        return cls(traj, keep, rows, log_rows)

    def record_signals(self, names: tuple[str, ...]) -> None:
        """Make room for a controller's internals, ``names`` (before the first step)."""
        self.traj.signal_names = tuple(names)
        self.traj.signals = np.zeros((self.log_rows, len(names)))

    def row(self, k: int) -> int:
        """The row of sample ``k`` in the window fields."""
        return k - self.w0

    def log_row(self, k: int) -> int:
        """The row of sample ``k`` in the log-only fields."""
        return min(k - self.w0, self.log_rows - 1)

    def roll(self, k: int) -> None:
        """Start the window at sample ``k`` (every earlier sample handed on), zeroed."""
        for name in WINDOW_FIELDS:
            getattr(self.traj, name)[:] = 0.0
        self.w0 = k

    def piece(self, i0: int, i1: int) -> Trajectory:
        """Samples ``i0 … i1 − 1`` (all in the window) as a Trajectory of views, for a log sink."""
        traj, w = self.traj, self.w0
        arrays = {k: getattr(traj, k)[i0:i1] if k in KEPT_FIELDS else getattr(traj, k)[i0 - w:i1 - w]
                  for k in ARRAY_FIELDS}
        fields = {k: getattr(traj, k) for k in RECORD_FIELDS if k not in ("n", "start")}
        return Trajectory(**arrays, **fields, n=i1 - i0, start=traj.start + i0)

    def result(self, share: bool = False) -> Trajectory:
        """The valid samples: all of them (``ALL``; ``share``: the arrays themselves when every
        sample is valid, not a copy), else the :data:`KEPT_FIELDS` (views) with the other
        arrays empty."""
        traj, n = self.traj, self.traj.n
        if self.keep is Keep.ALL:
            return traj if share and n == len(traj.t) else traj.truncated()
        arrays = {k: getattr(traj, k)[:n] if k in KEPT_FIELDS else getattr(traj, k)[:0] for k in ARRAY_FIELDS}
        return Trajectory(**arrays, **{k: getattr(traj, k) for k in RECORD_FIELDS})
