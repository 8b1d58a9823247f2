# @package _global_
# A perception-based inspector: experiment=inspector with the map features off (no unseen patches, no candidate
# viewpoints; the action frame follows the camera's boresight) and the camera's ray images on (depth, seen mask,
# segmentation at 32 x 32), which the shared actor reads through rsl-rl's CNNModel beside its own velocity,
# attitude, nearest surface, fuel, teammates and the team's coverage. The centralized critic reads state().
#   avist-ma train experiment=inspector_camera [wall_seconds=1800]
defaults:
  - inspector
env:
  images:
    channels: [depth, seen, segmentation]
  inspector:
    map_features: false
