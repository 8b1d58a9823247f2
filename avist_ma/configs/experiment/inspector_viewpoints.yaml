# @package _global_
# experiment=inspector with whole routes as actions: each agent's action scores the candidate viewpoints it
# observes (env.inspector.viewpoints, 4); where it has none to fly to (none yet, reached, or mostly seen) it takes
# the best-scored one no teammate holds, and its goal flies the route there the way the greedy planner flies its
# own (env.inspector.greedy: through within 2 m, braking under max_accel). The policy chooses where to go; the
# route there is flown for it. benchmarks/learn_inspect.py --budgets 5 10 15 30 --set env.inspector.action=viewpoint
# env.inspector.greedy.cruise=0.4 benchmarks it (docs/results.md), random choices over the same candidates beside it.
#   avist-ma train experiment=inspector_viewpoints [wall_seconds=1800]
defaults:
  - inspector
env:
  inspector:
    action: viewpoint
    greedy:
      cruise: 0.4            # routes at 0.2 m/s: on 10 m/s per craft they see 0.95 of the Gateway where 0.35 m/s
                             # runs the crafts dry first (0.91; docs/results.md); greedy, the baseline, flies the same
