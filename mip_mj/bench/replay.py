"""The physics floor of an episode, for ``python -m mip_mj.bench``: the same ``mj_step`` calls
the closed loop made, with no controller and no bookkeeping — its applied torques and its
disturbance table replayed open loop in compiled code (:func:`replay_steps`).

A bare loop from the upright keyframe is the issue's reference, but an episode's own physics
costs more or less than it (the robot moves, contacts change, randomized models differ). The
replay measures what the episode's physics alone costs, so that a figure can be split into
that physics and the loop's own work. It reproduces the episode's final state bit for bit
(tests/test_compiled.py).
"""

from __future__ import annotations

import time

import numpy as np

from mip_mj.numba_cache import cached_njit
from mip_mj.robot.params import MipParams
from mip_mj.scenario import Scenario
from mip_mj.sim import compiled_loop, native
from mip_mj.sim.episode import Episode
from mip_mj.sim.step import apply_forces_jit
from mip_mj.sim.trajectory import Trajectory


@cached_njit()
def replay_steps(ptrs, ctrl, qfrc, xfrc, dofs, u, ratio, ev_step, ev_val):
    """Control periods k = 0 … len(u) − 1: ``ctrl`` = u[k], then ``ratio`` × ``mj_step``, each
    step applying the table's disturbances (step indices ``ev_step``, values ``ev_val`` (·, 8)
    as in :func:`mip_mj.sim.compiled_loop.run_chunk`) where they switch."""
    e = 0
    for k in range(u.shape[0]):
        ctrl[0], ctrl[1] = u[k, 0], u[k, 1]
        for i in range(k * ratio, (k + 1) * ratio):
            while e < ev_step.shape[0] and ev_step[e] == i:
                apply_forces_jit(qfrc, xfrc, dofs, ev_val[e])  # as the closed loop applies them
                e += 1
            native.mj_step(ptrs[0], ptrs[1])


def replay(sc: Scenario, params: MipParams, seed: int, traj: Trajectory) -> tuple[float, Episode]:
    """Replay ``traj`` (an episode of ``sc`` on ``params`` with ``seed``, run on the compiled
    loop) on a fresh copy of its episode: (wall time of the physics, s; that episode, its
    data at the end of the replay)."""
    if not native.available():
        raise RuntimeError("the compiled replay needs libmujoco (mip_mj.sim.native)")
    ep = Episode(sc, params, seed)
    periods = traj.n - 1  # the last sample is recorded, not stepped
    steps, values = compiled_loop.disturbance_table(
        ep, 0, periods, compiled_loop.AppliedForces.of(ep.model) if ep.dist else None)
    m, d = ep.model, ep.data
    body, dofs = compiled_loop.acted_on(ep)
    u = np.ascontiguousarray(traj.u[:periods])
    with native.timers_off():  # as the closed loop steps
        t = time.perf_counter()
        replay_steps((m._address, d._address), d.ctrl, d.qfrc_applied, d.xfrc_applied[body], dofs, u, ep.ratio,
                     steps, values)
        return time.perf_counter() - t, ep
