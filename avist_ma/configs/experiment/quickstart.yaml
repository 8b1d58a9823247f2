# @package _global_
# The README's main job: a 4-CubeSat mixed team learns to inspect the Lunar Gateway for a few
# minutes on a 2-core CPU (PPO), then one 600 s episode is evaluated into a report.
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
  - override /agent: ppo
agent:
  n_envs: 16
  wall_seconds: 180
  reward_scale: 0.1
  curriculum_steps: 0      # inspect from the first step: a 3-minute run has no time for the track curriculum
