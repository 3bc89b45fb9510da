name: whale-p50-belief
description: >
  Beyond the thesis: the whale of whale-p50 (figures 5.4 and 5.5, perception level 50 %),
  tracked on a belief. The world model keeps a particle filter over the whale's position and
  velocity that also learns from the steps the camera looked and saw nothing; each step the
  vehicle plans on it (QMDP with an information bonus), keeps the whale in view and goes
  looking where the belief says it is when it has not been seen. It returns to the start
  when the belief's spread exceeds belief.spread_limit cells, or after follow_steps steps.
seed: 11
max_steps: 260
world:
  size: [30, 30, 30]
  start: [15, 7, 10]
  start_heading: N
vehicle:
  battery_wh: 1500
  sensors:
    camera: {range: 6, fov_deg: 180, detection_prob: 0.5}
mission:
  type: whale_tracking
  tracker: belief
  whale:
    path: [[2, 12, 10], [28, 12, 10], [28, 24, 10], [2, 24, 10]]
    speed: 0.5
    loop: true
  area: {lo: [1, 2, 5], hi: [28, 27, 15]}
  standoff: [2, 4]
  track_timeout: 10
  wait_timeout: 120
  min_tracking_steps: 60
  follow_steps: 120
plan: auto
adapter:
  algorithm: value_iteration
  gamma: 0.95
