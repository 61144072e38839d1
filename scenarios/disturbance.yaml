# The paper's Fig. 9: "a disturbance of 1 N m at 4.5 second". The paper states neither
# where it acts nor for how long. Here it is a MATCHED torque: 1 N m added to the wheel
# inputs (0.5 N m on each wheel, the same direction), for 1 s from t = 4.5 s. Matched is
# what eq. 36's delta(t) models (it enters through B, where the sliding mode term can
# cancel it), and 1 N m is within the switching gain gamma = epsilon + k = 0.8 N m per
# wheel channel (|xi| = 0.71). A lasting 1 N m pitch torque on the body itself cannot be
# balanced by any controller (it needs sin(phi) = 1/(M_b g h) = 0.65): see body_push below
# for a short push of that kind, via --set.
name: disturbance
description: H2-SMC holds position while a 1 N m matched torque acts on the wheels for 1 s at t = 4.5 s.
seed: 0
sim: {duration: 12.0}
controller:
  name: h2smc
  # boundary_layer: the sampling-aware default 0.021 (controllers/smc.py, from
  # python -m mip_mj.analyze robustness --boundary-layer). The paper's delta:
  #   --set controller.params.boundary_layer=0.001  (unstable sampled loop on 96 of the 256 corners)
  params: {epsilon: 0.75, k: 0.05}
initial: {phi: 0.0872665}        # 5 deg tilt at start, as in nominal.yaml
disturbances:
  - {target: wheel_torque, shape: pulse, magnitude: 1.0, start: 4.5, duration: 1.0, split: [0.5, 0.5]}
actuator: {torque_limit: 2.5}
success:
  max_abs_phi: 0.35
  max_final_position_error: 0.05
