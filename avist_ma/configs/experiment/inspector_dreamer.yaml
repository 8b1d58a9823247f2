# @package _global_
# The learned inspector with DreamerV3 instead of PPO: the same decision level, rows, team and
# target as experiment=inspector (one world model and actor-critic shared by every agent).
#   avist-ma train experiment=inspector_dreamer [agent_steps=900000] [wall_seconds=900]
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
  - override /agent: dreamer
env:
  goal: learned
  target_mix: [gateway, station-3, station-8, station-5]   # as experiment=inspector
  inspector:
    action: velocity_change  # as experiment=inspector
    max_accel: 0.01
    pilot_feedforward: false
    greedy:
      turn_cost: true
      pass_radius: 2.0
      cruise: 0.7
      coverage_goal: 0.95
  world:
    wheels:
      enabled: true
  safety:
    enabled: true
agent:
  n_envs: 16
  # Sized for PPO's budget of decisions on a CPU (benchmarks/learn_compare.py's DreamerV3 settings, without its
  # thrust-level ones): at the method's train ratio 32, imagining from every replayed step, DreamerV3 makes about
  # 60x fewer decisions than PPO in the same wall clock.
  train_ratio: 8.0           # replayed steps per agent-step (the method: 32)
  imag_last: 16              # imagine from the last 16 steps of each replayed sequence (the method: all 64)
  warmup: 100                # updates before the actor and critic learn (the method: 1000)
  lr: 1.0e-3                 # the world model (the method: 4e-5): it fits the replay in fewer updates
  ac_lr: 1.0e-4              # the actor and critic
