# Paper Table A1, validation physics: dt = 0.01 s, alpha = 40.
start_radius: 25.0        # rho_0 (m)
compile: false            # torch.compile the physics step (worth it for B >= 1024)
physics:
  sigma: 3.0
  beta: 40.0
  alpha: 40.0
  zeta: 4.0
  r_c: 0.1
  v_h: 12.0
  dt: 0.01
  force_cap: 1000.0       # cap on every pairwise force magnitude, as the authors' simulator; inf disables (.inf in yaml)
  min_distance: 1.0e-06
goal:
  radius: 5.0             # rho_G (m)
  trajectory: static      # static | linear | sigmoid
  center: [0.0, 0.0]
