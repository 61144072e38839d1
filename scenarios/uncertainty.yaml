# The paper's Fig. 8: one robot whose Table 1 parameters are each drawn uniformly within
# +-25 % (seed 7; --seed N draws another). The controller is designed on the nominal model
# and never sees the draw.
name: uncertainty
description: H2-SMC on a +-25 % parameter draw, from a 5 deg tilt, then a 0.5 m step.
seed: 7
robot:
  randomize: {fraction: 0.25}
sim: {duration: 12.0}
controller: {name: h2smc}
initial: {phi: 0.0872665}
reference:
  x: {value: 0.5, start: 2.0}
success:
  max_abs_phi: 0.35
  max_final_position_error: 0.05
