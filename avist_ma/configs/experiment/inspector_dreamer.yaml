# @package _global_
# The learned inspector with DreamerV3 instead of PPO: the same decision level, rows, team and
# target as experiment=inspector (one world model and actor-critic shared by every agent).
#   avist-ma train experiment=inspector_dreamer [wall_seconds=900]
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
  - override /agent: dreamer
env:
  goal: learned
  target_mix: [gateway, station-3, station-8, station-5]   # as experiment=inspector
  inspector:
    action: velocity_change  # each action changes the goal's velocity (the zero action coasts): over six seeds the
                             # ISS's median rose from 0.37 (action=move) to 0.42 (docs/results.md)
  safety:
    enabled: true
agent:
  n_envs: 16
