# The hierarchy experiment with no bound on any force (env.physics.force_cap=inf): the paper's
# equations (3)-(4) as printed, on the same episodes as `hierarchy`. Within r_c an unbounded
# alpha / r^2 between two targets flings them apart; `diagnostics=true` counts those flings, with and
# without another target within r_c (docs/model.md "Contact laws").
order: 32
title: "No bound on the forces: hierarchy vs P2P (N=2, M=5)"
paper_ref: "Sec. 5.1: both policies achieve 100% success; the learned one beats P2P on completion time and efficiency (p < 0.001)"
kind: evaluate
overrides: [level=selection, env.physics.force_cap=inf, diagnostics=true]
controllers: [mappo, p2p]
seeds: [0]
episodes: {quick: 100, paper: 1000}
metrics: [settling_time, path_length_final, jumps, flings_target_contact, flings_no_target_contact]
paper:
  mappo: {success_rate: 1.0}
  p2p: {success_rate: 1.0}
claims:
  - {metric: settling_time, better: lower, than: p2p}
  - {metric: path_length_final, better: lower, than: p2p}
