# @package _global_
# Multi-agent inspection: tracking of look-at orbits + safety + the team coverage reward.
# Reward = sum over env.reward of weight x term (functions in avist_ma/envs/rewards.py).
# The tracking terms are scaled by reward_params.tracking_scale = 1/208, so a perfect
# tracking step earns about 1 (16 + 64 + 128 = 208 at the reference weights): over a 600 s
# episode tracking is worth at most ~6000, full coverage 3000, one collision costs 10000.
env:
  task: inspect
  goal: orbit
  episode_seconds: 600.0
  reward:
    action_rate: -16.0
    action_magnitude: -16.0
    position_tracking: -2.0
    position_precision: 16.0
    orientation: 64.0
    calm: 128.0
    attitude: 0.0
    raw_action: -0.1
    angular_rate: 0.0
    coverage: 3000.0           # x newly seen area / total area (the team's reward, to every agent)
    proximity: -1.0            # x ((margin - clearance) / margin)^2 inside env.safety_margin
    collision: -10000.0        # once, when the agent collides
  inspector:                   # the decision level of env.goal=learned (avist_ma/envs/inspector.py)
    reward:                    # per decision, weight x term (the decision-level terms of avist_ma/envs/rewards.py)
      coverage: 100.0          # x newly seen reachable area / reachable area (the team's, to every agent)
                               # own_coverage: x reachable area the agent saw first / reachable area (its
                               # share of the team's; unset: not computed)
                               # chosen_unseen: x unseen reachable area in a chosen viewpoint's view /
                               # reachable area, the decision it is chosen (action=viewpoint or look; unset: 0)
      delta_v: -0.5            # x delta-v spent, m/s
      proximity: -1.0          # x ((margin - clearance) / margin)^2 at the decision's closest
      collision: -100.0        # once, when the agent collides
  reward_params:
    tracking_scale: 0.004807692307692308   # 1/208
    position_saturation: 8.0
    precision_scale: 0.1
    orientation_scale: 0.25
    calm_scale: 0.2
