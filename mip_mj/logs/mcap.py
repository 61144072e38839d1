"""Episode logs in MCAP (readable by Foxglove, and by Rerun's ``rerun mcap convert``).

Topics (log time = simulation time, ns; every control step):

- ``/mip/state`` (JSON): ``t, x, x_dot, psi, psi_dot, phi, phi_dot`` — paper state, SI, rad.
- ``/mip/control`` (JSON): ``t, T1, T2`` applied after saturation (N·m), ``T1_cmd, T2_cmd``
  as commanded, and the controller's internals by name (e.g. ``u_eq_1, u_sw_1, s_1``).
- ``/mip/reference`` (JSON): ``t`` and the reference state (same names as the state).
- ``/mip/disturbance`` (JSON, when the scenario has any): ``t`` and what is applied:
  ``wheel_T1, wheel_T2`` (N·m), ``torque_x..z`` (N·m), ``force_x..z`` (N), world frame.
- ``/tf`` (protobuf ``foxglove.FrameTransform``): ``world → chassis`` (the axle centre) and
  ``chassis → right_wheel``, ``chassis → left_wheel``, every ``logging.pose_period``
  (default 10 ms: the picture needs no more, and poses are half the cost of a log).

Every JSON channel has a JSON Schema (``jsonschema`` encoding). Metadata records
``scenario`` (the resolved scenario as JSON), ``params`` (the values used), ``run`` (seed,
status, versions); the compiled MJCF is the attachment ``model.xml``.

Crash safety: the writer streams while the episode runs, closing a chunk and flushing the
file every simulated second, under a temporary name that is renamed when complete. A
killed run leaves ``.<name>.part-<pid>``; :func:`read` recovers every finished chunk.
"""

from mip_mj.logs.mcap_reader import McapLog, pose_every, read, trajectory
from mip_mj.logs.mcap_writer import McapSink, frame_transforms

__all__ = ["McapLog", "McapSink", "frame_transforms", "pose_every", "read", "trajectory"]
