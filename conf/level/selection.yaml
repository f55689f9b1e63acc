# N herders, M targets, horizon t_h = 150 s (paper, section "Multiple Herders - Multiple Targets")
name: selection
n_herders: 2
n_targets: 5
horizon: 150.0
containment_time: 10.0
chi_star: 0.99
target_success: 0.995  # the bar MAPPO was trained to (docs/selection.md)
stop_on_target: false  # a warm start meets the bar at once: train for total_frames, keep the fastest at the bar
