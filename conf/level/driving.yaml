# One herder, one target, horizon t_h = 60 s (paper, section "One Herder - One Target")
name: driving
n_herders: 1
n_targets: 1
horizon: 60.0
containment_time: 10.0
chi_star: 0.99
target_success: 0.99   # training stops once 1000 validation episodes reach it
stop_on_target: true
