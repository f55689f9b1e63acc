# The hierarchy on GRITSBots in the Robotarium's own simulator (unicycles, barrier certificates); episodes are
# seeded start layouts (docs/robotarium.md).
order: 90
title: "Robotarium simulator (N=2, M=5 GRITSBots)"
paper_ref: "Sec. 5.4: the real-robot run settles within t* = 62.3 s with no simultaneous target selection"
kind: robotarium
controllers: [mappo, mappo_scratch]   # each in the same runs; the paper values are the default's
seeds: [0]
episodes: {quick: 2, paper: 10}
metrics: [settling_time, simultaneous_selection_fraction]
requires: {module: rps, install: "pip install -e '.[robotarium]'"}
paper:
  mappo: {success_rate: 1.0, "settling_time:median": 62.3, "simultaneous_selection_fraction:mean": 0.0}
