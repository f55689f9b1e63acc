# @package _global_
# level=scaling at N=10, M=100: radii scaled by sqrt(2) from the 5x50 preset so that targets per
# unit area stay the same (rho_0 = 35.4 m, rho_G = 14.1 m).
defaults:
  - scaling
  - _self_
level:
  n_herders: 10
  n_targets: 100
env:
  start_radius: 35.36
  goal:
    radius: 14.14
