# @package _global_
# experiment=inspector under the orbits' fuel: the goal's acceleration bounded, the pilot following the goal's
# position alone, and PPO learning a small residual over the greedy planner for the bound (turns priced in time,
# viewpoints flown through at 0.7 of the top speed, the team holding once it has seen 0.95 of the reachable area).
# The coverage is the planner's; the residual's small scale keeps a learner from undoing it on targets it never saw.
#   avist-ma train experiment=inspector_bounded [wall_seconds=1800]
defaults:
  - inspector
env:
  inspector:
    max_accel: 0.01
    pilot_feedforward: false
    residual: greedy
    residual_scale: 0.1
    greedy:
      turn_cost: true
      pass_radius: 2.0
      cruise: 0.7
      coverage_goal: 0.95
