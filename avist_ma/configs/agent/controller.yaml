# The classical baseline: shaped PD tracking + least-thrust allocation (no learning).
name: controller
position_bandwidth: 2.0    # rad/s
attitude_bandwidth: 2.0    # rad/s
authority_fraction: 0.9
feedforward: true
translation_feedforward: true   # the goal's velocity and acceleration too (the inspector's pilot: env.inspector.pilot_feedforward)
