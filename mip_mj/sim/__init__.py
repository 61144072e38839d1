"""The simulation loop: one episode of a scenario on the MuJoCo robot.

:mod:`.episode` is one episode, advanced a control period at a time (observe, act);
:mod:`.step` what one control step does, written once for every loop; :mod:`.loop` drives an
episode to its end (:func:`~mip_mj.sim.loop.simulate`), on the compiled loop
(:mod:`.compiled_loop`) or the Python stepper; :mod:`.samples` where its samples go, as much of
them as it keeps; :mod:`.trajectory` the record it returns; :mod:`.setup` the robot compiled,
the controller designed and the reused MjData; :mod:`.disturbance` the scenario's disturbances
on the model; :mod:`.native` MuJoCo's C functions called from compiled code."""
