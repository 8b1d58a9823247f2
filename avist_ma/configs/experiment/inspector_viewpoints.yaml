# @package _global_
# experiment=inspector with whole routes as actions: each agent's action scores the candidate viewpoints it
# observes (env.inspector.viewpoints, 4); where it has none to fly to (none yet, reached, or mostly seen) it takes
# the best-scored one no teammate holds, and its goal flies the route there the way the greedy planner flies its
# own (env.inspector.greedy: cruise 0.7, through within 2 m, braking under max_accel). The policy chooses where to
# go; the route there is flown for it. Random choices over the same candidates are its baseline
# (benchmarks/learn_inspect.py --budgets ... --set env.inspector.action=viewpoint).
#   avist-ma train experiment=inspector_viewpoints [wall_seconds=1800]
defaults:
  - inspector
env:
  inspector:
    action: viewpoint
