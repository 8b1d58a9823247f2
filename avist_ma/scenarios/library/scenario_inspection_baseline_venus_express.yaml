name: inspection_baseline_venus_express
description: "The scripted inspection baseline on the venus express: a mixed 1U/3U/6U/12U team, each agent on its assigned look-at orbit flown by the controller, safety filter on."
env:
  task: inspect
  target: venus_express
  n_agents: 4
  morphologies: [1U, 3U, 6U, 12U]
  safety: {enabled: true}
  fuel: {budget: .inf}   # the orbits' coverage unbounded; scenario_inspection_budget_gateway flies them on a budget
seed: 0
duration: 600
policy: controller
checks:
  - {type: no_collision}
  - {type: min_target_distance, at_least: 1.0}
  - {type: coverage, area: reachable, at_least: 0.99, by: 600}   # measured 0.9998, 90 % at 50 s
