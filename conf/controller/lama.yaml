# Lama & di Bernardo 2024: nearest-herder ownership, farthest owned target, straight-line driving
name: lama
gain: 8.0                # k (1/s) in u = -k (H - (T + delta * unit(T - c_G)))
delta: 1.5               # m
sensing_radius: .inf     # m; inf = herders see every target
rest_margin: 2.0         # with no target, wait at rho_G + 2 m
