name: pipeline-current
description: >
  Thesis figures 5.2 and 5.3. A counter flow runs across the first leg of the pipeline,
  strong enough to hold the vehicle in place. The vehicle does not know of it until it feels
  the drift. Without the replanner the track primitive cannot make progress and the mission
  fails; with it, the vehicle leaves the current and returns to the pipeline by another path.
seed: 2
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
currents:
  - name: counter flow
    lo: [10, 2, 22]
    hi: [14, 8, 29]
    direction: -x
    strength: 1.0
    speed_mps: 1.2  # continuous mode: faster than the vehicle's top surge (~1.0 m/s); grid mode ignores it
