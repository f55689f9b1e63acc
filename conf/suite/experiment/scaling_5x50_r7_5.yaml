# Scaling to large herds (docs/scaling.md): N x M = 5x50, goal radius rho_G = 7.5 m.
order: 71
title: "Scaling 5x50, rho_G 7.5 m"
paper_ref: "Sec. 5.2: at 5x50 the mean target distance falls below rho_G and chi reaches 1 (the paper's criterion)"
kind: evaluate
overrides: [level=scaling, env.goal.radius=7.5]
tier_overrides: {paper: [env.compile=true]}
controllers: [mappo, p2p, mappo_scratch]   # mappo_scratch: the heuristic-free hierarchy beside the default
seeds: [0]
episodes: {quick: 2, paper: 200}
metrics: [criterion_rate, chi_reached_one_rate, chi_after_first_minute, settling_time, path_length_final]
