name: pipeline-turbid
description: >
  A field fault as labs test it (SUAVE): halfway along the second leg the water turns
  turbid, and over 6 steps (60 s) the camera's range shrinks to a quarter, from 6 cells
  (30 m) to 1.5 cells (7.5 m). Once it is below the 2 cells pipeline inspection needs (the
  reward table's width) the camera counts as lost for inspection, the capability check of
  the camera track fails, the adapter replans with the imaging sonar, and the vehicle
  finishes the inspection with the sonar.
dynamics: continuous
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
    kind: visibility_changes
    factor: 0.25
    ramp_steps: 6
