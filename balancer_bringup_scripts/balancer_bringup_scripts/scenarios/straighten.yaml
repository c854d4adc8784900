# Fig. 3 (Sect. 7.1): straightening with perfect modelling.
# The robot starts balanced in the crouched pose and is commanded upright at t = 0.
name: straighten
description: "Fig. 3: balanced crouched (q2 = -90 deg) to upright (q2d = 0), perfect modelling"
duration: 5.0
control_period: 0.001
robot: table1_simulator
controller:
  name: angular_momentum
  model: same
  params: {pole: 7.0}
initial_state:
  q2: -90 deg
  q1: balanced
command:
  - {at: 0.0, step: 0 deg}
