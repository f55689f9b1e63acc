# @package _global_
# Tracking a moving goal (paper, "Extension to a tracking scenario"): N=2 herders, M=5 targets,
# the goal centre travels a sigmoid-like path from the bottom-left to the top-right of the start
# disk at 1/50 of v_H (0.24 m/s, 44 m in 183.5 s), the whole goal disk inside the start disk.
# Episodes do not stop at containment: they run to the horizon (the path's 183.5 s plus a 30 s
# settling window). The trained policies run unchanged on goal-relative observations.
# python evaluate.py level=tracking        (metrics: docs/model.md, "Tracking metrics")
level:
  name: tracking
  n_herders: 2
  n_targets: 5
  horizon: 215.0
  containment_time: 10.0
  chi_star: 0.99
  terminate_on_containment: false
  target_success: 0.95     # tracking success: time-averaged chi after first gathering >= 0.95 ...
  stop_on_target: false
env:
  goal:
    trajectory: tracking
    steepness: 6.0
