# Thesis 5.3 over 200 seeds per perception level: at 100 % and 75 % the whale is followed
# alike; at 50 % it is seen later and followed with a delay; at 25 % the track is lost and
# the vehicle returns to the start. Run it with
#   auvplan campaign run docs/campaigns/whale-perception.yaml --store whale.sqlite
#   auvplan campaign report whale.sqlite --by vehicle.sensors.camera.detection_prob --out whale-report
name: whale-perception
description: The whale-tracking mission at four perception levels, 200 seeds each.
missions: [whale-p100]
seeds: {from: 0, to: 199}
overrides:
  vehicle.sensors.camera.detection_prob: [1.0, 0.75, 0.5, 0.25]
timeout_s: 120
