name: thruster_stuck_off
description: "A 6U flies a circle (r = 5 m, 0.25 m/s) in free space; at 20 s one corner thruster sticks off for good. The controller, which does not know, must keep tracking on the seven left."
env:
  task: track
  goal: circle
  n_agents: 1
  morphologies: [6U]
seed: 0
duration: 120
policy: controller
events:
  - {time: 20.0, type: thruster_fault, agent: 0, thruster: 2, efficiency: 0.0}
checks:
  - {type: no_collision}
  - {type: position_error, after: 30.0, at_most: 0.3}
  - {type: delta_v, at_most: 25.0}   # measured 21.7 m/s: fighting the missing thruster costs ~4x the healthy fuel
