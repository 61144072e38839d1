"""An episode's log sinks: :class:`Logs`, the MCAP and the Rerun recording fed alike, and
:class:`SinkSpec`, the record they are made from — picklable, so that the sinks are made in
the run's log writer (:mod:`mip_mj.logs.log_process`), where their modules were imported while
the run set up, or in the run's process where no writer can run."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mip_mj.scenario.windows import Window
from mip_mj.sim.trajectory import Trajectory

if TYPE_CHECKING:
    import mujoco

    from mip_mj.logs.mcap.writer import McapSink
    from mip_mj.logs.rerun import RerunSink


@dataclass(frozen=True)
class SinkSpec:
    """The sinks of one episode's files: ``files`` (suffix → final path; ``.mcap`` and ``.rrd``
    are the logged ones), the MCAP's metadata ``meta``, poses on every ``pose_every``-th sample,
    ``disturbed`` (a disturbance channel), the MCAP's ``compression``, ``estimate`` (what the
    controller was given is logged beside the state), the disturbance ``windows`` (drawn in
    Rerun's plots). Calling it makes them (:class:`Logs`)."""

    files: dict[str, Path]
    meta: dict[str, Any]
    pose_every: int
    disturbed: bool
    compression: str
    estimate: bool
    windows: tuple[Window, ...]

    def __call__(self) -> Logs:
        mcap = rrd = None
        if ".mcap" in self.files:  # the sinks' modules: imported here, in a log writer ahead (log_process.WARM)
            from mip_mj.logs.mcap.writer import McapSink

            mcap = McapSink(self.files[".mcap"], self.meta, self.disturbed, self.pose_every,
                            compression=self.compression, with_estimate=self.estimate)
        if ".rrd" in self.files:
            from mip_mj.logs.rerun import RerunSink

            rrd = RerunSink(self.files[".rrd"], self.pose_every, list(self.windows), estimate=self.estimate)
        return Logs(mcap, rrd)


class Logs:
    """An episode's log sinks, the MCAP and the Rerun recording (either may be absent), fed
    alike: opened with the model, each chunk to each, closed or aborted together."""

    def __init__(self, mcap: McapSink | None, rrd: RerunSink | None = None) -> None:
        self.mcap, self.rrd = mcap, rrd
        self.sinks = [s for s in (mcap, rrd) if s is not None]

    def open(self, model: mujoco.MjModel, traj: Trajectory) -> None:
        for s in self.sinks:
            s.open(model, traj)

    def __call__(self, chunk: Trajectory) -> None:
        for s in self.sinks:
            s(chunk)

    def close(self, result: dict[str, Any]) -> None:
        """Finish both files (``result``: the MCAP's last metadata record) and move them into place."""
        if self.mcap is not None:
            self.mcap.close(result)
        if self.rrd is not None:
            self.rrd.close()

    def orphaned(self) -> None:
        """The run's process died (a log writer process goes on): the MCAP stays the unfinished,
        recoverable ``.part`` a killed run leaves, every chunk flushed; the recording is finished."""
        if self.rrd is not None:
            self.rrd.close()

    def abort(self) -> None:
        """Abort every sink, even when one of them raises (the first error is raised after)."""
        errors = []
        for s in self.sinks:
            try:
                s.abort()
            except BaseException as e:
                errors.append(e)
        if errors:
            raise errors[0]
