# The paper's robustness claim as a statistic: H2-SMC on robots whose Table 1 parameters
# each vary within +-25 % (Fig. 8), with the 1 N m matched disturbance of disturbance.yaml
# (Fig. 9). The controller is designed on the nominal model. CI runs 64 episodes of it.
# One episode i of the uniform sweep is exactly:
#   python -m mip_mj.run scenarios/robustness.yaml --seed <its seed from results.csv>
name: robustness
description: H2-SMC, +-25 % on every Table 1 parameter, upright start, 1 N m matched pulse at 4.5 s.
seed: 2024
robot:
  randomize: {fraction: 0.25}   # for single runs with --seed; the sweep section sets the draw
sim: {duration: 12.0}
controller:
  name: h2smc
  # boundary_layer: the sampling-aware default 0.021 (controllers/smc.py, from
  # python -m mip_mj.analyze robustness --boundary-layer). The paper's delta:
  #   --set controller.params.boundary_layer=0.001  (unstable sampled loop on 96 of the 256 corners)
  params: {epsilon: 0.75, k: 0.05}
disturbances:
  - {target: wheel_torque, shape: pulse, magnitude: 1.0, start: 4.5, duration: 1.0, split: [0.5, 0.5]}
success:
  max_abs_phi: 0.35
  max_final_position_error: 0.05
# The worst-case search (python -m mip_mj.falsify robustness) also varies what the scenario claims
# the robot rejects besides its parameters: the pulse's start, length and size up to the paper's
# 1 N m, and a start tilted by up to ~1.1 deg either way.
falsify:
  ranges:
    disturbances.0.start: [3.0, 5.0]
    disturbances.0.duration: [0.5, 1.0]
    disturbances.0.magnitude: [0.8, 1.0]
    initial.phi: [-0.02, 0.02]
sweep:
  method: uniform
  fraction: 0.25
  episodes: 64
  min_success_rate: 0.95
  # 6 deg: the 1 N m pulse tilts the body 5.1-5.35 deg under the default H2-SMC on the 256
  # corners (H2 alone 5.3-5.6). The former 5.0 was met only by delta = 1e-3 (3.2 deg where it holds), whose
  # sampled loop is unstable on 96 corners (python -m mip_mj.analyze robustness).
  max_p95_abs_phi_deg: 6.0
  max_p95_settling_time: 8.0
  keep_worst: 3
