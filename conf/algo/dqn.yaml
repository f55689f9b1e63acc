# DQN, fast preset for the batched env (default). What differs from the paper: docs/driving.md.
name: dqn
preset: fast
num_envs: 256
rollout_steps: 16
total_frames: 20000000
buffer_size: 1000000
minibatch_size: 1024      # paper: 64
updates_per_batch: 8
warmup_frames: 50000
lr: 2.5e-4                # paper: 5e-5
gamma: 0.99
eps_init: 1.0
eps_end: 0.05
eps_anneal_frames: 2000000
target_update_interval: 500   # gradient steps, used only without target_tau; paper: every 1e4 steps
target_tau: 0.005         # Polyak target update each gradient step (paper: hard copies)
loss_function: smooth_l1
double_dqn: true
max_grad_norm: 10.0
hidden: [256, 128]
features: relative        # [T, T - H] / rho_0 as PPO; paper: absolute [T, H]
feature_scale: 25.0       # for features=absolute (paper: raw positions, 1.0)
bins: 5
reward_scale: 0.01        # Q-values of order 10, not 1000: Huber gradients do not saturate (paper: 1)
reward: {k_a: 0.5, k_s: 1.0, k_c: 0.1, k_h: 5.0}
