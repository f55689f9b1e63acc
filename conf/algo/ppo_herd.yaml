# PPO fine-tuning of the herd driver (level=herd_driving): starts from the driver distilled from
# P2P's polar driving (python -m shepherd.experiment.imitation). The critic also sees all positions
# (the reward has a team term), and updates are small so that the warm start is refined, not lost.
# docs/selection.md says what it bought.
defaults:
  - ppo
  - _self_
preset: herd
num_envs: 512
rollout_steps: 64
total_frames: 8000000
epochs: 4
minibatch_size: 8192
lr: 5.0e-5
clip_epsilon: 0.1
entropy_coeff: 0.0
log_std_init: -1.0        # std 0.37 m/s around the warm start
max_grad_norm: 1.0
init_actor: driving_herd_bc
critic_warmup_iterations: 10
critic_state: true
# paper gains (k_c 0.001 there) plus a depth term for the own target and the team's excess distance
reward: {k_a: 0.05, k_s: 0.1, k_c: 0.01, k_h: 5.0, k_d: 0.05, k_t: 0.01}
