# Paper appendix, training protocol: dt = 0.05 s and alpha = 0 for numerical stability.
defaults:
  - validation
  - _self_
physics:
  alpha: 0.0
  dt: 0.05
