# The hierarchy experiment under the authors' simulator's contact law (env.physics.contact=kernel_cap,
# docs/model.md "Contact laws"): the same episodes as `hierarchy` (force_cap, the default law), so the
# two tables say what the law changes. The paper's figures came from that simulator.
order: 31
title: "Contact law kernel_cap: hierarchy vs P2P (N=2, M=5)"
paper_ref: "Sec. 5.1: both policies achieve 100% success; the learned one beats P2P on completion time and efficiency (p < 0.001)"
kind: evaluate
overrides: [level=selection, env.physics.contact=kernel_cap]
controllers: [mappo, p2p]
seeds: [0]
episodes: {quick: 100, paper: 1000}
metrics: [settling_time, path_length_final, jumps]
paper:
  mappo: {success_rate: 1.0}
  p2p: {success_rate: 1.0}
claims:
  - {metric: settling_time, better: lower, than: p2p}
  - {metric: path_length_final, better: lower, than: p2p}
