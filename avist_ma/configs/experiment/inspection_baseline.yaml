# @package _global_
# The scripted inspection baseline: each agent flies its assigned look-at orbit with the
# classical controller, the safety filter on. Every learned inspection policy is compared
# with its report:  avist-ma eval experiment=inspection_baseline target=iss
defaults:
  - override /task: inspect
  - override /target: gateway
  - override /spacecraft: mixed
  - override /agent: controller
env:
  world:
    wheels:
      enabled: true    # the inspection experiments' craft: reaction wheels turn it, the thrusters translate
  safety:
    enabled: true
