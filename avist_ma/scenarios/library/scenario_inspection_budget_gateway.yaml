name: inspection_budget_gateway
description: "The scripted inspection baseline on the gateway on the inspect task's delta-v budget (10 m/s per craft, 2 of it a braking reserve): reaction wheels turn the mixed 1U/3U/6U/12U team, the controller flies each craft's look-at orbit until it runs dry and brakes to a hold; safety filter on."
env:
  task: inspect
  target: gateway
  n_agents: 4
  morphologies: [1U, 3U, 6U, 12U]
  safety: {enabled: true}
  world: {wheels: {enabled: true}}
seed: 0
duration: 600
policy: controller
checks:
  - {type: no_collision}
  - {type: min_target_distance, at_least: 1.0}
  - {type: delta_v, at_most: 10.0}                               # never over the budget: measured 8.75 at most
  - {type: coverage, area: reachable, at_least: 0.65, by: 600}   # measured 0.676: dry at about 400 s (unbounded 0.787)
