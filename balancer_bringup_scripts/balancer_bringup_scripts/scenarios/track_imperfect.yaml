# Fig. 10 (Sect. 7.2): trajectory tracking with every imperfection of Sect. 7.2.
# The command of Fig. 5 (track.yaml: two steps, a ramp and a sine; the paper gives neither the
# ramp's times nor the sine's amplitude or frequency) with the imperfections of
# straighten_imperfect.yaml. Expect the tracking of Fig. 5 with an offset wherever the robot is
# not upright (docs/imperfections.md).
name: track_imperfect
description: "Fig. 10: two steps, a linear ramp and a sine, with the imperfections of Sect. 7.2"
duration: 40.0
control_period: 0.001
robot: table1_simulator
controller:
  name: angular_momentum
  model: table1_controller          # ii: model error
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
imperfections:
  delay: true                       # i
  encoders:                         # iii
    q1: {counts_per_rev: 8192}
    q2: {counts_per_rev: 512, gear_ratio: 66}
  observer: {rho: 200}              # iv
  actuator: true                    # v
