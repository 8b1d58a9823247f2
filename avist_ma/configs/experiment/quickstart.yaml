# @package _global_
# The README's main job: a 4-CubeSat mixed team (1U/3U/6U/12U) inspects the Lunar Gateway on a delta-v budget of
# 10 m/s per craft (the inspect task's default, env.fuel), for 4 minutes of training on a 2-core CPU, then one 600 s
# episode is evaluated into a report beside the scripted orbits on the same budget (coverage.png, fuel.png,
# heatmap.png, team_paths.png). The team flies experiment=inspector_bounded's decision level: the greedy
# next-best-view planner with a learned residual at a tenth of the action's range, so its coverage is the
# planner's: PPO alone reaches about a third of the Gateway in 4 minutes on the budget (docs/results.md). The
# full-budget recipe with seeds and baselines is benchmarks/learn_inspect.py --budgets.
defaults:
  - inspector_bounded
env:
  target_mix: []             # the Gateway alone: one core steps 16 envs fastest
agent:
  n_envs: 16
  wall_seconds: 240
  algorithm:
    num_mini_batches: 4      # 2048 rows per iteration in minibatches of 512
