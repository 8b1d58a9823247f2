# @package _global_
# A team of custom CubeSats. Each entry maps onto avist_ma.assets.spacecraft.Morphology;
# an unknown key or an invalid value fails at build, naming the key.
env:
  n_agents: 2
  morphologies:
    - name: custom_8U
      size: [0.2, 0.2, 0.2]        # full box edges along body x, y, z, m
      mass: 12.0                   # kg
      max_thrust: 0.8              # N per thruster at full command
      com_offset: [0.0, 0.0, 0.01] # centre of mass from the box centre, m
      # thruster direction coefficients (see the module doc); the layout must reach every
      # +-axis force and torque with nonnegative thrusts or the build fails
      radial: 0.4
      axial: 0.9
      tangential: 1.1
