# MAPPO exactly as the paper's appendix, over algo=mappo (MAPPOConfig's defaults in
# shepherd/algorithms/mappo.py): 32 actors x horizon 32, no minibatching, 10 epochs, lr 5e-4,
# no entropy bonus, from scratch over the frozen 1H1T PPO driver.
defaults:
  - mappo
  - _self_
preset: paper
num_envs: 32
rollout_steps: 32
total_frames: 120000000   # the paper's 2e5 episodes at up to 600 decisions each (stop earlier with time_budget_s)
epochs: 10
minibatch_size: 1024      # = 32 x 32: the whole batch
lr: 5.0e-4
max_grad_norm: null
critic_warmup_iterations: 0
driver: driving_ppo_paper   # the 1H1T driver trained with algo=ppo_paper (shepherd/pretrained/driving_ppo_paper.json)
warm_start: null
features: raw
critic_input: global     # the paper's global state, 14 numbers at N=2, M=5
