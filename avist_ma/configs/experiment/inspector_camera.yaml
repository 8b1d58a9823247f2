# @package _global_
# A perception-based inspector: experiment=inspector with the map features off (no unseen patches, no candidate
# viewpoints in the actor's observation) and the camera's ray images on (depth, seen mask, segmentation at 32 x 32,
# as a panorama about the camera, images.field=sphere, that sees surface up to 50 m off, images.sight=50, though
# only what lies within the camera's 10 m counts as inspected), which the shared actor reads through rsl-rl's
# CNNModel beside its own velocity, attitude, nearest surface, fuel, teammates and the team's coverage. It acts by
# pointing (env.inspector.action=look): a direction around its camera (look_field=sphere: azimuth and elevation,
# beyond what its images show) says where to look next, and its goal flies the route to the candidate viewpoint
# that looks nearest there, at 0.2 m/s (greedy.cruise 0.4, as experiment=inspector_viewpoints). The centralized
# critic reads state() with each agent's held viewpoint in it (critic_choice), and PPO's actor loss counts only the
# decisions that point (agent.choices_only: about one in thirty; at the others the action does nothing).
#   avist-ma train experiment=inspector_camera [wall_seconds=1800]
defaults:
  - inspector
env:
  images:
    channels: [depth, seen, segmentation]
    field: sphere
    sight: 50.0
  inspector:
    map_features: false
    action: look
    look_field: sphere
    critic_choice: true
    greedy:
      cruise: 0.4
agent:
  choices_only: true
