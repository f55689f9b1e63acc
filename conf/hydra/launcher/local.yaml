# The default launcher of `python train.py -m ...`: Hydra's joblib launcher, two jobs at a time
# (each with one torch thread). Kept here rather than in train.yaml so that another launcher
# (hydra/launcher=slurm, submitit_local) composes without joblib's keys.
defaults:
  - joblib
  - _self_

n_jobs: 2
