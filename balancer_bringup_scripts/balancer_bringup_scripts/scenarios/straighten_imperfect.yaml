# Fig. 8 (Sect. 7.2): straightening with every imperfection of Sect. 7.2.
# The straightening of Fig. 3 with: i the one-period delay, ii the controller's estimated model
# (Table 1, right column), iii quantising encoders, iv Harnefors-Nee velocity observers and
# v the DC motor, gearbox and PI velocity servo. Each switch is described in docs/imperfections.md.
name: straighten_imperfect
description: "Fig. 8: crouched to upright with the imperfections of Sect. 7.2"
duration: 5.0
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
imperfections:
  delay: true                       # i: output appears one period after sampling
  encoders:                         # iii: 8192 counts/rev; 512 counts/rev behind 66:1
    q1: {counts_per_rev: 8192}
    q2: {counts_per_rev: 512, gear_ratio: 66}
  observer: {rho: 200}              # iv: eqs (25)-(26)
  actuator: true                    # v: Table 2 motor, 66:1 at 70 %, PI servo 15/200, +-48 V
