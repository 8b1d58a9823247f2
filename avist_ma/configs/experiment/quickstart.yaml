# @package _global_
# The README's main job: a 4-CubeSat mixed team (1U/3U/6U/12U) inspects the Lunar Gateway on a delta-v budget of
# 10 m/s per craft (the inspect task's default, env.fuel), for 4 minutes of training on a 2-core CPU, then one 600 s
# episode is evaluated into a report beside the scripted orbits on the same budget (coverage.png, fuel.png,
# heatmap.png, team_paths.png). The team flies experiment=inspector_viewpoints' decision level: PPO chooses which
# candidate viewpoint each craft flies to next, and the route there is flown for it (random choices over the same
# candidates see less: docs/results.md). The full-budget recipe with seeds and baselines is
# benchmarks/learn_inspect.py --budgets.
defaults:
  - inspector_viewpoints
env:
  target_mix: []             # the Gateway alone: one core steps 16 envs fastest
agent:
  n_envs: 16
  wall_seconds: 240
  algorithm:
    num_mini_batches: 4      # 2048 rows per iteration in minibatches of 512
