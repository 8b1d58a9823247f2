# @package _global_
# Multi-agent inspection: tracking of look-at orbits + safety + the team coverage reward.
env:
  task: inspect
  goal: orbit
  episode_seconds: 600.0
