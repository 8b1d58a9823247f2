# @package _global_
# The camera inspector with DreamerV3: experiment=inspector_dreamer's learner on experiment=inspector_camera's
# observations and actions (map features off, the camera's depth, seen mask and segmentation as a 32 x 32 panorama
# seeing 50 m; pointing around the camera where to look next, routes at 0.2 m/s). The world model encodes the
# images with its CNN beside the vector encoder and reconstructs them (agents/dreamer/images.py).
#   avist-ma train experiment=inspector_dreamer_camera [agent_steps=200000] [wall_seconds=1800]
defaults:
  - inspector_dreamer
env:
  images:
    channels: [depth, seen, segmentation]
    field: sphere
    sight: 50.0
  inspector:
    map_features: false
    action: look
    look_field: sphere
    greedy:
      cruise: 0.4
