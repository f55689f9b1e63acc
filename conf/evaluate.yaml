# python evaluate.py [level=driving|selection] [controller=p2p|lama] [episodes=1000] [seed=0]
#                    [compare=[p2p,lama]] [save_trajectories=true] [video=false]
defaults:
  - evaluate_schema
  - level: selection
  - env: validation
  - controller: p2p
  - _self_

episodes: 1000
seed: 0
batch_size: null        # environments stepped together; null = all episodes in one batch
compare: null           # e.g. [p2p,lama]: same episodes for each, box plots + Mann-Whitney U
save_trajectories: false
video: true             # GIF of episode 0
plots: true
progress: true
device: cpu

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
