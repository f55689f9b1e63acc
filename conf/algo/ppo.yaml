# PPO, fast preset for the batched env (default). What differs from the paper: docs/driving.md.
name: ppo
preset: fast
num_envs: 1024            # paper: 8 actors
rollout_steps: 64         # paper: horizon 4096
total_frames: 12000000
epochs: 4                 # paper: 10
minibatch_size: 4096      # paper: 128
lr: 5.0e-4
gamma: 0.98
gae_lambda: 0.95
clip_epsilon: 0.2
critic_coeff: 0.5
entropy_coeff: 0.02       # paper: 0.1 (drives the std up without bound with clipped actions)
log_std_init: 1.0         # paper: not given
normalize_advantage: true
max_grad_norm: null
hidden: [64, 64, 64, 64, 64]
features: relative        # [T, T - H] / rho_0
reward: {k_a: 0.05, k_s: 0.1, k_c: 0.001, k_h: 5.0}
