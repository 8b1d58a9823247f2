# @package _global_
# The learned inspector: PPO (one actor shared by every agent, a centralized critic on state())
# on the decision level of task=inspect (env.goal=learned), the classical controller as pilot.
#   avist-ma train experiment=inspector [target=venus_express] [wall_seconds=600]
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
  - override /agent: ppo
env:
  goal: learned
  safety:
    enabled: true            # the braking filter under the pilot: goals are outside the standoff, the craft too
agent:
  n_envs: 16
  num_steps_per_env: 32      # decisions per env per iteration
  reward_scale: 1.0          # decision rewards are O(1) already (coverage 100 x new fraction)
  curriculum_steps: 0        # the decision level has no curriculum
  save_interval: 20
  actor:
    distribution_cfg:
      init_std: 0.5          # goal moves, not thrusts: explore a good part of the 0.5 m move
