# @package _global_
env:
  target: gateway
