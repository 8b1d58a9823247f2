# avist_ma config. Groups: task/, target/, spacecraft/, agent/ (ppo, controller), experiment/ (presets).
# Build an env from it with avist_ma.make(overrides=["task=inspect", "target=iss", ...]).
defaults:
  - task: track
  - target: none
  - spacecraft: mixed
  - agent: ppo
  - _self_
  - optional experiment: null

adapter: batched   # batched | pettingzoo | gymnasium | rsl_rl
n_envs: 1
seed: 0
env: {}            # any EnvConfig field, e.g. env.episode_seconds=30 or env.world.decimation=2
