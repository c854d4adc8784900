# Fig. 6 (Sect. 7.1): effect of the pole location on the straightening motion.
# The straightening of Fig. 3, run once per pole in `sweep`; the paper does not list its poles.
# Beyond about -11 the wrong-way motion is so large that the tip of link 2 hits the ground.
name: poles
description: "Fig. 6: straightening with the poles at -4, -5.5, -7, -8.5 and -10"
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
sweep:
  parameter: pole
  values: [4.0, 5.5, 7.0, 8.5, 10.0]
