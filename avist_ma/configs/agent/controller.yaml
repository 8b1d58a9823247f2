# The classical baseline: shaped PD tracking + least-thrust allocation (no learning).
name: controller
position_bandwidth: 2.0    # rad/s
attitude_bandwidth: 2.0    # rad/s
authority_fraction: 0.9
feedforward: true
