# @package _global_
# The README's main job: a 4-CubeSat mixed team (1U/3U/6U/12U) learns where to fly and look
# around the Lunar Gateway: PPO on the decision level (env.goal=learned, one goal move per
# agent per second) over the thrust-level PPO pilot shipped in the package, for 4 minutes
# on a 2-core CPU; then one 600 s episode is evaluated into a report beside the scripted
# orbits (coverage.png, heatmap.png, team_paths.png). The full-budget recipe with seeds and
# baselines is benchmarks/learn_inspect.py.
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
  - override /agent: ppo
env:
  goal: learned
  inspector:
    pilot: default           # avist_ma/pilots/track_ppo.pt (pilot=controller: the classical controller)
    max_lead: 2.0            # goals at most 2 m ahead of where each craft coasts to: the shipped pilot never met
                             # goal errors of 5-10 m in training and can lose a craft chasing one
  safety:
    enabled: true            # the braking filter under the pilot (it also keeps every craft inside the goals' zone: keep_in)
agent:
  n_envs: 16
  num_steps_per_env: 32      # decisions per env per iteration
  wall_seconds: 240
  reward_scale: 1.0          # decision rewards are O(1) already
  curriculum_steps: 0        # the decision level has no curriculum
  save_interval: 20
  actor:
    distribution_cfg:
      init_std: 0.5          # goal moves, not thrusts
