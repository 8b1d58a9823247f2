name: crossing_paths_safety_filter
description: "Two 3U CubeSats swap places on crossing paths in free space, timed to meet at the crossing, with the safety filter on; it must keep their boxes apart."
env:
  task: track
  n_agents: 2
  morphologies: [3U, 3U]
  safety: {enabled: true, margin: 1.0}
seed: 0
duration: 60
policy: controller
initial:
  - {agent: 0, position: [-6.0, 0.0, 0.0]}
  - {agent: 1, position: [0.0, -6.0, 0.0], quaternion: [0.7071068, 0.0, 0.0, 0.7071068]}
goals:
  - {agent: 0, position: [6.0, 0.0, 0.0], rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}
  - {agent: 1, position: [0.0, 6.0, 0.0], rotation: [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}
checks:
  - {type: no_collision}
  - {type: min_agent_distance, at_least: 0.5}
