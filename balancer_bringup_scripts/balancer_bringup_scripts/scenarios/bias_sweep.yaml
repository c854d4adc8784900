# Beyond the paper (docs/integral_action.md): the straightening of Fig. 11, every imperfection of
# Sect. 7.2, with the passive-encoder bias swept from -3 to +3 deg (Sect. 7.3 used +1 deg).
# Compare the paper's controller with the extension:
#   balancer-sim compare bias_sweep --controllers angular_momentum,angular_momentum_integral
name: bias_sweep
description: "Straightening with the Sect. 7.2 imperfections and a q1 encoder bias of -3..+3 deg"
duration: 6.0
control_period: 0.001
robot: table1_simulator
controller:
  name: angular_momentum_integral
  model: table1_controller
  params: {pole: 7.0}
initial_state:
  q2: -90 deg
  q1: balanced
command:
  - {at: 0.0, step: 0 deg}
imperfections:
  delay: true
  encoders:
    q1: {counts_per_rev: 8192}
    q2: {counts_per_rev: 512, gear_ratio: 66}
  observer: {rho: 200}
  actuator: true
sweep:
  parameter: q1_bias_deg
  values: [-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0]
