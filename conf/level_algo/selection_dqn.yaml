# DQN with parameter sharing at the selection level (level=selection algo=dqn), fast preset.
# Layered over conf/algo/dqn.yaml; what differs from the paper: docs/selection.md.
hidden: [512, 256]
features: polar           # obs / rho_0 plus angles around the goal (paper: raw)
num_envs: 256
rollout_steps: 8
total_frames: 4000000
minibatch_size: 1024
updates_per_batch: 4
warmup_frames: 20000
lr: 1.0e-4
gamma: 0.99
eps_init: 0.2             # the warm start already picks well: explore around it
eps_end: 0.02
eps_anneal_frames: 1000000
target_tau: 0.005
reward_scale: 0.01
n_w: 5
driver: driving_herd
warm_start: p2p
warm_start_episodes: 256
warm_start_steps: 3000
reward: {k_t: 1.0}
