name: pipeline-nominal
description: >
  Thesis figure 5.1. The vehicle dives from the surface to the pipeline's entrance and
  tracks it with the camera to its end; nothing goes wrong, so the initial plan succeeds.
seed: 1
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
