# Beyond the paper (docs/failure.md, 'Late and lost commands'): Fig. 3's straightening with a
# fixed delay between the controller and the plant, swept from 0 to 50 ms: up to which delay does
# the paper's controller still balance? The link is the one the ROS relay node applies in real
# time (balancer-bringup --link-delay), as the real-time plant sees it: a delay d shifts the
# commands by floor(d / Ts) periods. 10 s, so that 'settled' means settled.
name: link_delay_sweep
description: "Straightening (Fig. 3) with a link delay of 0..50 ms between controller and plant"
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
  parameter: link_delay_ms
  values: [0, 5, 10, 15, 20, 25, 30, 35, 38, 39, 40, 42, 43, 45, 50]
