# @package _global_
# The paper's task: each agent follows its own goal (random velocities by default).
env:
  task: track
  goal: random_walk
  episode_seconds: 60.0
