# PPO exactly as the paper's Table A2 (8 actors x 4096 steps, minibatch 128, 10 epochs), over
# algo=ppo (the fast preset: PPOConfig's defaults in shepherd/algorithms/ppo.py).
defaults:
  - ppo
  - _self_
preset: paper
num_envs: 8
rollout_steps: 4096
total_frames: 24000000    # about 2e4 episodes
epochs: 10
minibatch_size: 128
entropy_coeff: 0.1
log_std_init: 0.0
hidden: [64, 64, 64, 64, 64]   # Table A2: five hidden layers of 64 (the fast preset has three)
lr: 5.0e-4
validate_every_frames: 1000000
