# Balance from a 5° forward tilt with the paper's H2 sliding mode controller, Table 1 robot.
name: nominal
description: H2-SMC balances the Table 1 robot from a 5 deg tilt back to upright at x = 0.
seed: 0
sim: {duration: 10.0, timestep: 0.001, control_period: 0.001}
controller: {name: h2smc}
initial: {phi: 0.0872665}        # 5 deg, leaning forward
actuator: {torque_limit: 2.5}    # N m per wheel
success:
  max_abs_phi: 0.35              # rad (20 deg)
  max_final_position_error: 0.05 # m
  max_settling_time: 8.0         # s, position and pendulum
