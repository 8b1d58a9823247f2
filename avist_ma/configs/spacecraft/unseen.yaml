# @package _global_
# Two craft no training config flies (benchmarks/paper.py part d): a 2U and an asymmetric box with
# its centre of mass off-centre. Entries map onto avist_ma.assets.spacecraft.Morphology.
env:
  n_agents: 2
  morphologies:
    - name: 2U
      size: [0.10, 0.10, 0.227]
      mass: 2.66
      max_thrust: 0.2
    - name: asym_8kg
      size: [0.15, 0.25, 0.30]
      mass: 8.0
      max_thrust: 0.6
      com_offset: [0.02, -0.03, 0.04]
