# DQN with parameter sharing exactly as the paper's appendix, over algo=dqn_ps (DQNPSConfig's
# defaults in shepherd/algorithms/dqn_ps.py): one Q-network 512-256 for all herders, one replay
# buffer, lr 1e-4, epsilon decay 5e-5 per step, target copy every 1e3 steps, minibatch 64,
# gamma 0.99, over the frozen 1H1T PPO driver, from scratch.
defaults:
  - dqn_ps
  - _self_
preset: paper
features: raw
num_envs: 1
rollout_steps: 1
total_frames: 2000000
minibatch_size: 64
updates_per_batch: 1
warmup_frames: 1000
eps_init: 1.0
eps_end: 0.05
eps_anneal_frames: 19000  # 1 -> 0.05 at 5e-5 per step
target_update_interval: 1000
target_tau: null
double_dqn: false
max_grad_norm: null
reward_scale: 1.0
feature_scale: 1.0
driver: driving_ppo
warm_start: null
