"""One episode's record: plain numpy arrays sampled at every control step.

Metrics and both loggers read this object. Units SI; the state is the paper's
``[x, ẋ, ψ, ψ̇, φ, φ̇]``; torques in N·m; ``disturbance`` columns are
``DISTURBANCE_NAMES`` (wheel torques, then the body torque and force in the world frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mip_mj.plant import STATE_NAMES

DISTURBANCE_NAMES = ("wheel_T1", "wheel_T2", "torque_x", "torque_y", "torque_z", "force_x", "force_y", "force_z")


@dataclass
class Trajectory:
    t: np.ndarray  # (N,) s, simulation time
    state: np.ndarray  # (N, 6) true paper state
    measured: np.ndarray  # (N, 6) what the controller saw (state + sensor noise)
    reference: np.ndarray  # (N, 6) reference state
    u_cmd: np.ndarray  # (N, 2) controller output [T1, T2], N·m
    u: np.ndarray  # (N, 2) applied after saturation, held until the next sample
    disturbance: np.ndarray  # (N, 8) applied at the sample, DISTURBANCE_NAMES
    signals: np.ndarray  # (N, k) controller internals, signal_names
    qpos: np.ndarray  # (N, nq) MuJoCo generalized positions (for 3D poses)
    signal_names: tuple[str, ...]
    status: str = "ok"  # "ok" | "fallen" | "diverged"
    reason: str = ""
    n: int = 0  # number of valid samples
    meta: dict = field(default_factory=dict)

    @classmethod
    def allocate(cls, n: int, nq: int, signal_names: tuple[str, ...]) -> Trajectory:
        z = np.zeros
        return cls(
            t=z(n), state=z((n, 6)), measured=z((n, 6)), reference=z((n, 6)), u_cmd=z((n, 2)),
            u=z((n, 2)), disturbance=z((n, len(DISTURBANCE_NAMES))), signals=z((n, len(signal_names))),
            qpos=z((n, nq)), signal_names=tuple(signal_names),
        )

    def truncated(self) -> Trajectory:
        """The valid part (``n`` samples) as a new Trajectory sharing no buffers."""
        n = self.n
        arrays = {k: getattr(self, k)[:n].copy() for k in ARRAY_FIELDS}
        return Trajectory(**arrays, signal_names=self.signal_names, status=self.status,
                          reason=self.reason, n=n, meta=dict(self.meta))

    def column(self, name: str) -> np.ndarray:
        """A state column by its paper name (``"phi"``, ``"x_dot"``, ...)."""
        return self.state[: self.n, STATE_NAMES.index(name)]

    @property
    def duration(self) -> float:
        return float(self.t[self.n - 1]) if self.n else 0.0


ARRAY_FIELDS = ("t", "state", "measured", "reference", "u_cmd", "u", "disturbance", "signals", "qpos")
