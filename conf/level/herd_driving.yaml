# Driving inside a herd: N=2 herders, M=5 targets, each herder's target chosen by P2P selection,
# the action its velocity. Fine-tunes a driver where the hierarchy uses it (docs/selection.md).
name: herd_driving
n_herders: 2
n_targets: 5
horizon: 150.0
containment_time: 10.0
chi_star: 0.99
target_success: 0.995
stop_on_target: false  # the warm-started driver is at the bar from the start: keep the fastest at the bar
