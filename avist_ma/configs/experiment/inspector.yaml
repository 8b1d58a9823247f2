# @package _global_
# The learned inspector: PPO (one actor shared by every agent, a centralized critic on state())
# on the decision level of task=inspect (env.goal=learned), the classical controller as pilot.
#   avist-ma train experiment=inspector [wall_seconds=600] [env.target_mix=[]]
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
  - override /agent: ppo
env:
  goal: learned
  # training envs split over the Gateway and three procedural stations (station-<seed>: a 116 m
  # truss, a 62 m and a 38 m station; avist_ma/assets/targets.py random_station); evaluation flies
  # env.target. On the Gateway alone PPO learns the Gateway: on the ISS its team flew off once the
  # near surface was seen. env.target_mix=[] trains on env.target alone.
  target_mix: [gateway, station-3, station-8, station-5]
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
