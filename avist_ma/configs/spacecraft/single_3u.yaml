# @package _global_
env:
  n_agents: 1
  morphologies: [3U]
