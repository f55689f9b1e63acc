# DQN as the paper's Table A2, over algo=dqn (DQNConfig's defaults in shepherd/algorithms/dqn.py).
# "Exploration rate decay 1e-3" is read as a linear decrease of epsilon by 1e-3 per episode
# (1 -> 0.05 over 950 episodes of about 600 steps).
defaults:
  - dqn
  - _self_
preset: paper
num_envs: 1
rollout_steps: 1
total_frames: 6000000     # about 5e3 episodes
minibatch_size: 64
updates_per_batch: 1
warmup_frames: 1000
lr: 5.0e-5
eps_anneal_frames: 570000
target_update_interval: 10000
double_dqn: false
max_grad_norm: null
features: absolute
feature_scale: 1.0
target_tau: null
reward_scale: 1.0
