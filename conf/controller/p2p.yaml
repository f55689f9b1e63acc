# Auletta et al. 2022 dynamic peer-to-peer selection + polar driving (docs/baselines.md)
name: p2p
behind_distance: 1.5     # m behind the target on the goal->target ray
park_margin: 2.0         # park at rho_G + 2 m when the chosen target is already inside
reselect_interval: 0.3   # s between re-selections (Auletta et al.)
k_radial: 8.0            # 1/s
k_angular: 8.0           # 1/s
align_angle: 0.5         # rad; go round the goal until this close in angle
