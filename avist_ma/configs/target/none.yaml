# @package _global_
# free space (track only)
env:
  target: null
