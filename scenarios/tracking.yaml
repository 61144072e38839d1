# Drive to a desired position: a 0.5 m step at t = 1 s (the paper does not give its step
# size; 0.5 m is ours). Compared with the paper's Table 2 row for the controller.
name: tracking
description: H2-SMC drives the robot 0.5 m forward from upright rest.
seed: 0
paper: table2
sim: {duration: 10.0}
controller: {name: h2smc}
reference:
  x: {value: 0.5, start: 1.0}    # m
actuator: {torque_limit: 2.5}
success:
  max_abs_phi: 0.35
  max_final_position_error: 0.02
  max_settling_time: 8.0
