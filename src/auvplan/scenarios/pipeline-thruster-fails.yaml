name: pipeline-thruster-fails
description: >
  A field fault as labs test it (SUAVE): at step 40, on the first leg, the port thruster's
  propeller fouls and gives only 5 % of its thrust. Its current sensor reports it at once;
  the allocation is redone over the thrusters left, the top surge speed drops from 1.0 to
  0.2 m/s (heading and depth can still be held), so every forward move is flown a third
  as fast and lasts three times as long. The vehicle completes the inspection, later and
  with more energy than pipeline-nominal. Lose the thruster entirely (remaining 0) and it
  can hold no heading: the thrusters capability fails and it makes an emergency surface.
dynamics: continuous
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
events:
  - at_step: 40
    kind: thruster_fails
    thruster: port
    remaining: 0.05
