# Fig. 13 (Sect. 8): straightening with perfect modelling, for comparing controllers.
# Fig. 3's motion: balanced crouched (q2 = -90 deg), commanded upright at t = 0. The file names
# one controller; a comparison overrides it (Scenario.with_overrides(controller=...)), and every
# controller should then run with its own defaults, the paper's Sect. 8 settings: poles at -7 for
# ours and Grizzle's, -5 for Berkemeier & Fearing's, Q = I and R = 100 for the LQR. The file names
# the LQR because with_overrides carries over the parameters whose names the new controller
# shares: naming angular_momentum would carry its pole (7) to Berkemeier & Fearing's (unstable).
name: compare_straighten
description: "Fig. 13: crouched (q2 = -90 deg) to upright, perfect modelling, for comparisons"
duration: 8.0
control_period: 0.001
robot: table1_simulator
controller:
  name: lqr
  model: same
initial_state:
  q2: -90 deg
  q1: balanced
command:
  - {at: 0.0, step: 0 deg}
