# Training physics for the herd driver: the paper's dt = 0.05 s but with the short-range repulsion
# on (alpha = 40, as in validation), so the driver learns among contacts it will meet.
defaults:
  - validation
  - _self_
physics:
  alpha: 40.0
  dt: 0.05
