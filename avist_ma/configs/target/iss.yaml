# @package _global_
env:
  target: iss
