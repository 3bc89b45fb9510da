name: whale-p100
description: >
  Thesis figures 5.4 and 5.5, perception level 100 %. The vehicle waits at the start until
  its camera perceives the whale, follows it at a stand-off distance inside the area without
  hitting it, and returns to the start point when the track is lost (no sighting for
  track_timeout steps). Each step the camera perceives a whale in view with probability
  1.0.
seed: 11
max_steps: 200
world:
  size: [30, 30, 30]
  start: [15, 7, 10]
  start_heading: N
vehicle:
  battery_wh: 1500
  sensors:
    camera: {range: 6, fov_deg: 180, detection_prob: 1.0}
mission:
  type: whale_tracking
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
