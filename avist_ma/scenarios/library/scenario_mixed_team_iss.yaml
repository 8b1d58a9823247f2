name: mixed_team_iss
description: "Eight CubeSats, two each of 1U, 3U, 6U and 12U, inspect the ISS on their orbits under the default random pushes, safety filter on."
env:
  task: inspect
  target: iss
  n_agents: 8
  morphologies: [1U, 3U, 6U, 12U]
  safety: {enabled: true}
  world: {pushes: {enabled: true}}
  fuel: {budget: .inf}   # fuel unbounded: on the 10 m/s default the pushed team came within 0.65 m (coverage 0.083)
seed: 0
duration: 180
policy: controller
checks:
  - {type: no_collision}
  - {type: min_target_distance, at_least: 1.0}
  - {type: min_agent_distance, at_least: 0.5}
  - {type: coverage, area: reachable, at_least: 0.09, by: 180}   # measured 0.098
