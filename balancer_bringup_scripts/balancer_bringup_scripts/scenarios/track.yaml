# Fig. 5 (Sect. 7.1): trajectory tracking with perfect modelling.
# The paper shows two steps (t = 0 and t = 5 s), a linear ramp and a sine, over about 40 s, but
# gives neither the ramp's times nor the sine's amplitude or frequency. Our choice:
#   0 s   step to upright (0 deg)          -- repeats Fig. 3
#   5 s   step to crouched (-90 deg)       -- repeats Fig. 4
#   10 s  ramp to 0 deg over 10 s          (9 deg/s)
#   20 s  sine of amplitude 30 deg at 0.1 Hz around 0 deg for 20 s (two periods)
# (a faster or larger sine is tracked with a larger overshoot: 45 deg at 0.2 Hz overshoots by
# about 12 deg; the paper calls its overshoot "slight", which fits this slower sine)
# The tracking metrics look at the ramp and the sine (10-40 s).
name: track
description: "Fig. 5: two steps, a linear ramp and a sine, perfect modelling"
duration: 40.0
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
  - {at: 5.0, step: -90 deg}
  - {at: 10.0, ramp: 0 deg, duration: 10.0}
  - {at: 20.0, sine: 30 deg, frequency: 0.1, duration: 20.0}
metrics:
  step: 0
  tracking_window: [10.0, 40.0]
