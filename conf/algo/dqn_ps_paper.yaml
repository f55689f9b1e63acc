# DQN with parameter sharing exactly as the paper's appendix, over algo=dqn_ps (DQNPSConfig's
# defaults in shepherd/algorithms/dqn_ps.py): one Q-network 512-256 for all herders on raw
# (unscaled) positions, one replay buffer, lr 1e-4, target copy every 1e3 steps, minibatch 64,
# gamma 0.99, over the frozen 1H1T PPO driver, from scratch.
# "Exploration rate decay 1e-3 (5e-5)" is read as at the driving level (dqn_paper.yaml): a linear
# decrease per episode, so epsilon goes 1 -> 0.05 over 19,000 episodes, about 11.4M decisions at
# the 600 decisions (150 s / 0.25 s) of an episode that runs to the horizon, as untrained ones do.
defaults:
  - dqn_ps
  - _self_
preset: paper
features: raw
num_envs: 1
rollout_steps: 1
total_frames: 120000000   # the paper's 2e5 episodes at up to 600 decisions each (stop earlier with time_budget_s)
minibatch_size: 64
updates_per_batch: 1
warmup_frames: 1000
eps_init: 1.0
eps_end: 0.05
eps_anneal_frames: 11400000  # 19,000 episodes x 600 decisions (see above)
target_update_interval: 1000
target_tau: null
double_dqn: false
max_grad_norm: null
reward_scale: 1.0
feature_scale: 1.0
driver: driving_ppo_paper   # the 1H1T driver trained with algo=ppo_paper (shepherd/pretrained/driving_ppo_paper.json)
warm_start: null
