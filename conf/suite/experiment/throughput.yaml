# The headline speed figures (docs/benchmarks.md): the physics, the simulator and the evaluator, as
# env-steps/s and as ratios to the compiled physics measured in the same run.
order: 99
title: "Throughput headline"
kind: headline
controllers: [mappo, p2p]
seeds: [0]
episodes: {quick: 50, paper: 1000}
metrics: []
replaceable: false
options:
  args: {quick: [--train-frames, "65536"]}
