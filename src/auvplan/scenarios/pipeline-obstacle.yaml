name: pipeline-obstacle
description: >
  An obstacle (a dropped container) lies across the second leg of the pipeline; it is not
  on the chart. The imaging sonar detects it on approach; the adapter replans around it and
  the vehicle completes the inspection without touching it.
seed: 3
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
  - at_step: 0
    kind: obstacle_appears
    obstacle: {lo: [19, 11, 26], hi: [21, 12, 28]}
