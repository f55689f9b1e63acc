# @package _global_
# Scaling to a large herd by topological sensing (paper, "Scalability to large-scale settings"):
# N=5 herders, M=50 targets; each herder observes its own position, its nearest other herder and
# its 5 nearest targets, the exact layout the N=2, M=5 selector was trained on, and its choice
# among those 5 maps back to the global target. No retraining. The paper gives no radii or horizon:
# rho_0 = 25 m as in training; rho_G = 10 m, 6.3 m^2 of goal per target (rho_G = 5 m would leave
# 1.6 m^2 each, against 15.7 m^2 for 5 targets at N=2, M=5; at rho_G = 5 m neither
# controller contains all 50);
# 300 s, twice the N=2, M=5 horizon. level=scaling_10x100 doubles the herd.
# python evaluate.py level=scaling                 (N=5, M=50, 1000 episodes; episodes=200 is the protocol)
level:
  name: scaling
  n_herders: 5
  n_targets: 50
  horizon: 300.0
  containment_time: 10.0
  chi_star: 0.99
  sensed_targets: 5
  target_success: 0.95
  stop_on_target: false
env:
  start_radius: 25.0
  goal:
    radius: 10.0
