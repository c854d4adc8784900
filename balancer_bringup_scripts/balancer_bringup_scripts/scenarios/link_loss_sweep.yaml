# Beyond the paper (docs/failure.md, 'Late and lost commands'): Fig. 3's straightening with every
# command lost with probability 0..99 % (seeded, so reproducible; the plant holds the last
# command it got). The plant's command watchdog (50 ms without a fresh command, plus any link
# delay) is in the loop as on the real-time graph; `--watchdog 10` shows the control law alone.
name: link_loss_sweep
description: "Straightening (Fig. 3) with 0..99 % of the commands lost between controller and plant"
duration: 10.0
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
imperfections:
  link: {delay: 0.0, loss: 0.0, seed: 1}
sweep:
  parameter: link_loss
  values: [0, 0.1, 0.3, 0.5, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99]
