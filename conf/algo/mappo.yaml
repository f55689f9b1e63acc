# MAPPO, fast preset for the batched selection env (default at level=selection).
# What differs from the paper and what it bought: docs/selection.md.
name: mappo
preset: fast
num_envs: 256             # paper: 32 actors
rollout_steps: 32         # decisions per env per iteration (paper: horizon 32)
total_frames: 4000000     # decisions x envs
epochs: 4                 # paper: 10
minibatch_size: 4096      # paper: no minibatching
lr: 1.0e-4                # paper: 5e-4 (fine-tuning a warm start)
gamma: 0.98
gae_lambda: 0.95
clip_epsilon: 0.2
critic_coeff: 0.5
entropy_coeff: 0.0
normalize_advantage: true
max_grad_norm: 1.0
hidden: [256, 128]
features: polar           # obs / rho_0 plus angles around the goal (paper: raw)
critic_hidden: [256, 128]
critic_warmup_iterations: 20  # critic-only updates before the warm-started actor changes (paper: none)
n_w: 5                    # physics steps per decision during training (0.25 s at dt = 0.05)
driver: driving_herd      # paper: driving_ppo (the 1H1T driver)
warm_start: p2p           # behaviour-clone P2P's choices first (paper: from scratch, null)
warm_start_episodes: 256
warm_start_steps: 3000
reward: {k_t: 0.01, k_u: 0.0}
