"""One episode with its log files: the MCAP and the Rerun recording streamed while it runs,
then the optional .npz trajectory and the .json summary, each written under a temporary
name and renamed when complete, never over an existing file. Without the .npz the episode
is streamed (:func:`mip_mj.sim.loop.simulate` ``stream``): its memory stays bounded."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import mujoco

import mip_mj
from mip_mj.analysis.stability import law_of
from mip_mj.controllers import Controller, effective_params
from mip_mj.logs import log_process, npz
from mip_mj.logs.files import release, unique_stem, write_atomic
from mip_mj.logs.sinks import SinkSpec
from mip_mj.robot.params import MipParams
from mip_mj.scenario import Scenario
from mip_mj.scenario.draws import episode_params
from mip_mj.scenario.windows import disturbance_windows
from mip_mj.sim.loop import chunk_samples, simulate
from mip_mj.sim.setup import make_controller
from mip_mj.sim.stops import raise_stops, stops_deferred
from mip_mj.sim.trajectory import Trajectory
from mip_mj.verdict.outcome import Outcome, evaluate
from mip_mj.verdict.summary import as_json


@dataclass(frozen=True)
class Outputs:
    """Which logs an episode writes, and into which folder (the ``.json`` summary always; the
    ``.npz`` trajectory when the scenario's ``logging.npz`` asks)."""

    folder: Path
    mcap: bool = True
    rerun: bool = True

    @classmethod
    def of(cls, sc: Scenario, folder: str | Path | None = None, no_mcap: bool = False,
           no_rerun: bool = False) -> Outputs:
        """The scenario's ``logging`` settings, less what a command's ``--no-mcap`` / ``--no-rerun`` turn off."""
        return cls(Path(folder or sc.logging.out), sc.logging.mcap and not no_mcap, sc.logging.rerun and not no_rerun)


def run_logged(sc: Scenario, outputs: Outputs, params: MipParams | None = None,
               controller: Controller | None = None,
               writer: log_process.Writer | None = None) -> tuple[Trajectory, Outcome, dict]:
    """Run one episode with its log files, as ``python -m mip_mj.run`` does.

    The MCAP and the .rrd are streamed while it runs (by a writer process where one can be
    forked), then the .npz trajectory (``logging.npz``) and the .json summary are written.
    Every file is written under a temporary name and renamed when complete; nothing existing
    is overwritten; Ctrl-C ends the episode and the logs of what ran are still written.

    Parameters
    ----------
    sc : Scenario
        What to run.
    outputs : Outputs
        The folder and which logs to write.
    params : MipParams, optional
        A given parameter set; the scenario's draw when None.
    controller : Controller, optional
        One already built from the scenario; built here when None.
    writer : log_process.Writer, optional
        A log writer forked ahead (:func:`mip_mj.logs.log_process.fork_writer`): given its job
        here, or cancelled when nothing is logged (its forker cancels it too, after: a no-op once
        it has its job); one is forked when the logs open when None.

    Returns
    -------
    traj : Trajectory
        Whole with ``logging.npz``, else t, state and u (what the verdict reads).
    outcome : Outcome
        The verdict.
    record : dict
        The .json summary, with the paths of the files written.
    """
    out_dir = outputs.folder
    out_dir.mkdir(parents=True, exist_ok=True)
    suffixes = ((".json",) + ((".npz",) if sc.logging.npz else ()) + ((".mcap",) if outputs.mcap else ())
                + ((".rrd",) if outputs.rerun else ()))
    stem = unique_stem(out_dir, sc.name, sc.seed, suffixes)
    try:
        return _write(sc, {s: stem.with_name(stem.name + s) for s in suffixes}, params, controller, writer)
    finally:
        release(stem)


def estimated(sc: Scenario) -> bool:
    """Whether the logs of ``sc``'s episodes record what the controller was given (``measured``:
    /mip/estimate, the ``_est`` series) beside the state: where that is not the true state, with
    sensor noise (a nonzero ``sensor_noise.std``) or a board's ``sensors`` (its estimator's output)."""
    return any(sc.sensor_noise.std.values()) or getattr(sc, "sensors", None) is not None


def _write(sc: Scenario, files: dict[str, Path], params: MipParams | None, controller: Controller | None,
           writer: log_process.Writer | None) -> tuple[Trajectory, Outcome, dict]:
    """The episode into ``files`` (suffix → path). Ctrl-C ends the episode (status
    ``interrupted``) and the logs of what ran are still written; any error while writing
    removes the unfinished files and is raised."""
    controller = make_controller(sc) if controller is None else controller
    params = episode_params(sc, sc.seed) if params is None else params
    meta = {"scenario": sc.model_dump(mode="json"), "params": params.as_dict(),
            "controller_params": effective_params(sc.controller.name, sc.controller.params),
            "run": {"seed": sc.seed, "mip_mj": mip_mj.__version__, "mujoco": mujoco.__version__,
                    "source": sc.source}}
    estimate = estimated(sc)
    logged = {suffix: f for suffix, f in files.items() if suffix in (".mcap", ".rrd")}
    spec = SinkSpec(logged, meta, max(1, round(sc.logging.pose_period / sc.sim.control_period)),
                    bool(sc.disturbances), sc.logging.mcap_compression, estimate,
                    tuple(disturbance_windows(sc.disturbances, sc.sim.duration)))
    logs = None
    if not logged and writer is not None:
        writer.cancel()
    elif logged:  # written by a second process, off the loop's core, where it can run
        logs = (log_process.LogProcess(spec, list(logged.values()), estimate, chunk_samples(sc), writer)
                if writer is not None or log_process.available() else spec())
    try:
        traj = simulate(sc, params, sink=logs,  # the loop holds Ctrl-C off while it hands a chunk on
                        on_model=logs.open if logs else None, controller=controller,
                        keep_on_interrupt=True, stream=".npz" not in files)
        # the episode is over: a stop while the logs close (the writer finishing, the recording
        # flushed: up to a second or so for a long run) waits until every file is written
        with stops_deferred() as stops:
            if logs:
                logs.close({"result": {"status": traj.status, "reason": traj.reason, "samples": traj.n}})
    except BaseException:
        if logs:
            logs.abort()
        raise
    outcome = evaluate(sc, traj, law_of(controller))
    record = as_json(sc, traj, outcome, [str(f) for f in files.values()])
    if ".npz" in files:
        npz_meta = {**meta, "status": traj.status, "reason": traj.reason}
        write_atomic(files[".npz"], lambda p: npz.write(p, traj, npz_meta))
    write_atomic(files[".json"], lambda p: p.write_text(json.dumps(record, indent=2) + "\n"))
    raise_stops(stops)  # a stop that came while the logs closed: now, with every file whole
    return traj, outcome, record
