# @package _global_
env:
  target: venus_express
