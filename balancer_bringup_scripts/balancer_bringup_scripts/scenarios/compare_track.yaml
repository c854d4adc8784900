# Fig. 15 (Sect. 8): trajectory tracking with perfect modelling, for comparing controllers.
# The command of Fig. 5 (see track.yaml for the choices made where the paper gives no numbers):
# steps to upright at 0 s and to crouched at 5 s, a ramp to 0 deg over 10 s from 10 s, and a
# sine of 45 deg at 0.2 Hz from 20 s to 40 s. The paper compares only ours and Grizzle's here;
# the file names Grizzle's with its defaults (poles at -7), which a comparison carries over
# unchanged to ours (see compare_straighten.yaml). The linear controllers can be run too: they
# regulate to the instantaneous q2d (docs/comparison.md).
name: compare_track
description: "Fig. 15: the Fig. 5 command (steps, ramp, sine), perfect modelling, for comparisons"
duration: 40.0
control_period: 0.001
robot: table1_simulator
controller:
  name: grizzle
  model: same
initial_state:
  q2: -90 deg
  q1: balanced
command:
  - {at: 0.0, step: 0 deg}
  - {at: 5.0, step: -90 deg}
  - {at: 10.0, ramp: 0 deg, duration: 10.0}
  - {at: 20.0, sine: 45 deg, frequency: 0.2, duration: 20.0}
metrics:
  step: 0
  tracking_window: [10.0, 40.0]
