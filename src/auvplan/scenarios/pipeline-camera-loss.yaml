name: pipeline-camera-loss
description: >
  The camera fails halfway along the second leg. The imaging sonar still works, so the
  capability check of the camera track fails, the adapter replans with the sonar's reward
  table, and the vehicle completes the inspection with the sonar.
seed: 4
max_steps: 600
world:
  size: [30, 30, 30]
  start: [2, 2, 0]
  start_heading: E
vehicle:
  battery_wh: 1500
  reserve_fraction: 0.1
mission:
  type: pipeline_tracking
  pipeline: [[5, 5, 27], [20, 5, 27], [20, 22, 27], [8, 22, 27]]
plan: auto
adapter:
  algorithm: value_iteration
  gamma: 0.98
events:
  - on_enter: {lo: [19, 12, 25], hi: [21, 14, 29]}
    kind: camera_fails
