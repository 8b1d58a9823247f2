# @package _global_
# The paper's task: each agent follows its own goal (random velocities by default).
# Reward = sum over env.reward of weight x term; each term is one function in
# avist_ma/envs/rewards.py (its docstring says what it measures). A new term: one function
# there, one line here. Overrides merge onto these: env.reward.angular_rate=-0.1 changes one.
env:
  task: track
  goal: random_walk
  episode_seconds: 60.0
  reward:                      # the reference implementation's weights (the paper's Table 1)
    action_rate: -16.0         # x mean (u_t - u_{t-1})^2, u the applied thrust fraction
    action_magnitude: -16.0    # x mean u^2 (fuel)
    position_tracking: -2.0    # x d^2, saturating at reward_params.position_saturation
    position_precision: 16.0   # x P = 1 - tanh(d / precision_scale)
    orientation: 64.0          # x P (1 - tanh(|R_rel - I| / orientation_scale))
    calm: 128.0                # x orientation term x (1 - tanh(|du| / calm_scale))
    attitude: 0.0              # x (1 - cos theta) / 2 at any distance (not a reference term)
    raw_action: -0.1           # x mean excess of the raw action beyond [-1, 1], squared
    angular_rate: 0.0          # x |omega|^2 (not a reference term)
  reward_params:
    position_saturation: 8.0   # m^2
    precision_scale: 0.1       # m
    orientation_scale: 0.25
    calm_scale: 0.2
