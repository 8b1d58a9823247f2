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
  inspector:
    action: velocity_change  # each action changes the goal's velocity: the zero action coasts, and a policy need
                             # not ask for its velocity again every second
    max_accel: 0.01          # the goal's velocity turns at most 0.01 m/s^2: on a delta-v budget, exploring at the
                             # unbounded rate empties a craft in 30 s, before it has seen anything
    pilot_feedforward: false # the position-only pilot: a quarter less fuel for the same plan (benchmarks/fuel_levers.py)
    greedy:                  # the greedy baseline planned for the bound (env.inspector.greedy)
      turn_cost: true
      pass_radius: 2.0
      cruise: 0.7
      coverage_goal: 0.95
  world:
    wheels:
      enabled: true          # reaction wheels turn the craft, the thrusters only translate: 30 % less fuel
  safety:
    enabled: true            # the braking filter under the pilot: goals are outside the standoff, the craft too
agent:
  n_envs: 64                 # 16 per target: each target's core has a fixed cost per step, so 64 envs step 2.25x
                             # the agent-decisions per second of 16 (benchmarks/inspector_throughput.py --mix --envs 16 64)
                             # and PPO collects 1.9x the decisions in the same wall clock
  num_steps_per_env: 32      # decisions per env per iteration
  reward_scale: 1.0          # decision rewards are O(1) already (coverage 100 x new fraction)
  curriculum_steps: 0        # the decision level has no curriculum
  save_interval: 20
  algorithm:
    num_mini_batches: 16     # 8192 rows per iteration in minibatches of 512, as 16 envs had with 4
  actor:
    distribution_cfg:
      init_std: 0.5          # goal moves, not thrusts: explore a good part of the 0.5 m move
