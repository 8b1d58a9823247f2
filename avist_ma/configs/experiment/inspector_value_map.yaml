# @package _global_
# The value-map camera pointer (agent=value_map) on experiment=inspector_camera's observations and actions: the
# look inspector pointing over the camera's 32 x 32 panorama of depth, seen mask and segmentation (seeing 50 m),
# routes at 0.2 m/s, trained on the Gateway and three procedural stations. Its recipe in docs/results.md: two rounds,
# random pointing then its own fit (230,400 decisions, about 4,000 pointings).
#   avist-ma train experiment=inspector_value_map [seed=3] [agent_steps=230400] [wall_seconds=1800]
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
  - override /agent: value_map
env:
  goal: learned
  target_mix: [gateway, station-3, station-8, station-5]   # as experiment=inspector
  images:
    channels: [depth, seen, segmentation]
    field: sphere
    sight: 50.0
  inspector:
    map_features: false
    action: look
    look_field: sphere
    max_accel: 0.01          # as experiment=inspector
    pilot_feedforward: false
    greedy:
      turn_cost: true
      pass_radius: 2.0
      cruise: 0.4            # as experiment=inspector_camera
      coverage_goal: 0.95
  world:
    wheels:
      enabled: true
  safety:
    enabled: true
