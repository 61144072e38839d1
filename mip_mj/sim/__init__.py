"""The simulation loop: one episode of a scenario on the MuJoCo robot.

:mod:`.episode` builds it (model, controller, disturbances, buffers) and runs it, on the
compiled loop (:mod:`.compiled_loop`) or the Python one; :mod:`.step` is what one control step
does, written once for both; :mod:`.setup` the controller design and the reused MjData;
:mod:`.disturbance` the scenario's disturbances as arrays; :mod:`.trajectory` the record it
returns; :mod:`.native` MuJoCo's C functions called from compiled code."""
