"""Episode logs in MCAP (readable by Foxglove, and by Rerun's ``rerun mcap convert``).

Topics (log time = ``origin_ns`` + simulation time, ns; every control step), each a
protobuf channel whose schema record holds a ``FileDescriptorSet``:

- ``/mip/state`` (``mip.State``): ``t, x, x_dot, psi, psi_dot, phi, phi_dot`` — paper state, SI, rad.
- ``/mip/control`` (``mip.Control``): ``t, T1, T2`` applied after saturation (N·m), ``T1_cmd,
  T2_cmd`` as commanded, and the controller's internals by name (e.g. ``u_eq_1, u_sw_1, s_1``).
- ``/mip/reference`` (``mip.Reference``): ``t`` and the reference state (same names as the state).
- ``/mip/disturbance`` (``mip.Disturbance``, when the scenario has any): ``t`` and what is
  applied: ``wheel_T1, wheel_T2`` (N·m), ``torque_x..z`` (N·m), ``force_x..z`` (N), world frame.
- ``/mip/estimate`` (``mip.Estimate``, when the controller was given something other than the
  true state: sensor noise, a board's estimator): ``t`` and what it was given (same names as the
  state); read back as the Trajectory's ``measured``.
- ``/tf`` (``foxglove.FrameTransform``): ``world → chassis`` (the axle centre) and
  ``chassis → right_wheel``, ``chassis → left_wheel``, every ``logging.pose_period``
  (default 10 ms: the picture needs no more).
- ``/mip/scene`` (``foxglove.SceneUpdate``): the robot's shapes, once per chunk.

The ``mip.*`` messages are flat: every field a ``double`` (``t`` is field 1, then the names
in order), always all written, so each channel's messages have one fixed length and are
built and read back as numpy arrays (:mod:`mip_mj.logs.mcap.protobuf`). Each field's unit
and description is its comment in the descriptor and an entry of the metadata record
``units`` (``"/mip/state.phi": "body pitch from upright, positive leaning forward [rad]"``).
Metadata records ``scenario`` (the resolved scenario, flattened, and as JSON), ``params``
(the values used), ``run`` (seed, versions), ``controller``, ``log_time``, ``result``; the
compiled MJCF is the attachment ``model.xml``. Logs written before the protobuf channels
(JSON with JSON Schemas) are still read.

Crash safety: one lz4 (or zstd: ``logging.mcap_compression``) chunk per sink call (one
simulated second), flushed to the OS before the call returns, under a temporary name renamed when complete. A killed run
leaves ``.<name>.part-<pid>``; :func:`read` and :func:`iter_pieces` recover every finished chunk.
"""

from mip_mj import lazy_exports

# Each name is imported from its module when first used: a log writer imports the writer only.
__getattr__, __dir__ = lazy_exports(__name__, {
    "reader": ("McapLog", "iter_pieces", "pose_every", "read", "trajectory"),
    "writer": ("McapSink", "frames"),
})

__all__ = ["McapLog", "McapSink", "frames", "iter_pieces", "pose_every", "read", "trajectory"]
