name: station_keeping_gateway_array
description: "A 3U holds station 4 m off the Gateway's starboard solar array, camera on the array, under the default random pushes (every 5-20 s, up to 2 N and 0.087 N m for 0.1 s)."
env:
  task: inspect
  target: gateway
  n_agents: 1
  morphologies: [3U]
  world: {pushes: {enabled: true}}
seed: 0
duration: 90
policy: controller
initial:
  - {agent: 0, position: [-8.9, 12.0, 4.0]}
goals:
  - {agent: 0, position: [-8.9, 12.0, 4.0]}    # attitude: camera toward the nearest surface (the array)
checks:
  - {type: no_collision}
  - {type: min_target_distance, at_least: 3.0}   # a lower bound (field error + box radius); the box is ~3.8 m off the array
  - {type: recovers_after_push, at_most: 0.1, within: 5.0}
  - {type: position_error, at_most: 0.25}
