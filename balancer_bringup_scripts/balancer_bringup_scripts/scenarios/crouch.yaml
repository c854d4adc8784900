# Fig. 4 (Sect. 7.1): crouching with perfect modelling.
# The robot starts balanced upright and is commanded to the crouched pose at t = 0.
name: crouch
description: "Fig. 4: balanced upright (q2 = 0) to crouched (q2d = -90 deg), perfect modelling"
duration: 6.0
control_period: 0.001
robot: table1_simulator
controller:
  name: angular_momentum
  model: same
  params: {pole: 7.0}
initial_state:
  q2: 0 deg
  q1: balanced
command:
  - {at: 0.0, step: -90 deg}
