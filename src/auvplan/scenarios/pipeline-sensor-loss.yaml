name: pipeline-sensor-loss
description: >
  Camera and imaging sonar both fail halfway along the second leg. No plan can still
  inspect the pipeline, so the executive runs emergencySurface and the mission is aborted.
seed: 5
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
  - on_enter: {lo: [19, 12, 25], hi: [21, 14, 29]}
    kind: sonar_fails
