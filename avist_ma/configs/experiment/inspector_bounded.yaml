# @package _global_
# experiment=inspector with the policy's action a small residual over the greedy planner (planned for the bound, as
# experiment=inspector's greedy baseline). The coverage is the planner's; the residual's small scale keeps a learner
# from undoing it on targets it never saw.
#   avist-ma train experiment=inspector_bounded [wall_seconds=1800]
defaults:
  - inspector
env:
  inspector:
    residual: greedy
    residual_scale: 0.1
