# @package _global_
# Four mixed CubeSats inspecting the Lunar Gateway, 16 envs in rows (rsl-rl).
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
adapter: rsl_rl
n_envs: 16
