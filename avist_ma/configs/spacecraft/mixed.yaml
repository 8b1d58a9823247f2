# @package _global_
# A mixed team: agent k flies morphologies[k mod 4].
env:
  n_agents: 4
  morphologies: [1U, 3U, 6U, 12U]
  morphology_draw: cycle
