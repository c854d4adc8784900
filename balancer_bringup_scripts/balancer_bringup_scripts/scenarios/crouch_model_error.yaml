# Sect. 7.2 ii on its own: crouching with the controller's estimated model (Table 1, right
# column) and an otherwise perfect robot (ideal torque source, exact sensors). The gravity
# compensator tau_g is computed with the wrong c5, which leaves the paper's controller a
# steady-state offset when crouched; the extension removes it (docs/integral_action.md).
name: crouch_model_error
description: "Crouching with model error only (Table 1 estimated model, ideal actuator and sensors)"
duration: 6.0
control_period: 0.001
robot: table1_simulator
controller:
  name: angular_momentum_integral
  model: table1_controller
  params: {pole: 7.0}
initial_state:
  q2: 0 deg
  q1: balanced
command:
  - {at: 0.0, step: -90 deg}
