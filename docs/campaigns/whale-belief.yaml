# Issue 13: the thesis tracker and the belief tracker side by side, 50 seeds per perception
# level. The belief twins (whale-p*-belief) are the thesis scenarios with
# mission.tracker: belief. Run it, then the trackers' table from the stored logs, with
#   auvplan campaign run docs/campaigns/whale-belief.yaml --store whale-belief.sqlite
#   python -m auvplan.demo trackers whale-belief.sqlite
# (docs/scenarios.md, "Whale tracking on a belief", gives the table this produced).
name: whale-belief
description: The thesis and belief whale trackers at four perception levels, 50 seeds each.
missions:
  - whale-p100
  - whale-p100-belief
  - whale-p75
  - whale-p75-belief
  - whale-p50
  - whale-p50-belief
  - whale-p25
  - whale-p25-belief
seeds: {from: 0, to: 49}
timeout_s: 300
