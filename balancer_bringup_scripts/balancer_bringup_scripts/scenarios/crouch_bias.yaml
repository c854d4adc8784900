# Fig. 12 (Sect. 7.3): crouching with every imperfection of Sect. 7.2 and a 1 deg
# bias on the passive-joint encoder (Sect. 7.3).
# The crouching of Fig. 4 with: i the one-period delay, ii the controller's estimated model
# (Table 1, right column), iii quantising encoders, iv Harnefors-Nee velocity observers and
# v the DC motor, gearbox and PI velocity servo. Each switch is described in docs/imperfections.md.
name: crouch_bias
description: "Fig. 12: crouching with the Sect. 7.2 imperfections and a 1 deg bias on q1"
duration: 6.0
control_period: 0.001
robot: table1_simulator
controller:
  name: angular_momentum
  model: table1_controller          # ii: model error
  params: {pole: 7.0}
initial_state:
  q2: 0 deg
  q1: balanced
command:
  - {at: 0.0, step: -90 deg}
imperfections:
  delay: true                       # i: output appears one period after sampling
  encoders:                         # iii: 8192 counts/rev; 512 counts/rev behind 66:1
    q1: {counts_per_rev: 8192, bias: 1 deg}   # 7.3: the encoder reads q1 + 1 deg
    q2: {counts_per_rev: 512, gear_ratio: 66}
  observer: {rho: 200}              # iv: eqs (25)-(26)
  actuator: true                    # v: Table 2 motor, 66:1 at 70 %, PI servo 15/200, +-48 V
