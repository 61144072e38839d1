# The paper's Fig. 4: sliding mode control alone, with a pole-placement nominal gain
# (slow, well-damped poles; controllers/smc.py DEFAULT_POLES).
name: smc_only
description: Unit-vector SMC with a pole-placement gain drives the robot 0.5 m forward.
seed: 0
paper: table2
sim: {duration: 20.0}
controller: {name: smc}
reference:
  x: {value: 0.5, start: 1.0}
success:
  max_abs_phi: 0.35
  max_final_position_error: 0.05
