# P2P: dynamic peer-to-peer target selection with polar driving (Auletta et al. 2022). The
# baseline of every comparison (evaluate.py's default baseline=p2p). No learning.
defaults:
  - /controller_schema/p2p@_here_
  - _self_
name: p2p
behind_distance: 1.5  # m, > 0: the herder aims this far behind its target on the goal->target ray
park_margin: 2.0      # m, >= 0: with its target inside the goal, park this far outside the goal's edge
decision_interval: 0.3  # s, >= 0: time between target re-selections; Auletta et al. use 0.3 s
k_radial: 8.0         # 1/s, >= 0: radial tracking gain of the polar drive
k_angular: 8.0        # 1/s, >= 0: angular tracking gain; tangential speed k_angular * r * dtheta
align_angle: 0.5      # rad, >= 0: closer than this to its aim point the herder may cut inside the goal
lookahead: 0.0        # s, in [0, 2]: once gathered, select on targets shifted by this much of their velocity; 0 = Auletta et al.
