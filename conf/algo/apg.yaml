# Analytic policy gradient through the differentiable physics: fine-tunes the herd driver
# (python train.py level=herd_driving algo=apg env=training_herd). Not in the paper; what it
# bought is in docs/selection.md.
name: apg
preset: herd
num_envs: 512
rollout_steps: 40          # back-propagation window (steps of dt)
total_frames: 12288000     # envs x steps: 600 iterations
lr: 5.0e-5
gamma: 1.0                 # unused (undiscounted window cost)
minibatch_size: 1          # unused
max_grad_norm: 1.0
episode_time: 40.0         # s before an env restarts; episodes are staggered
reselect_interval: 0.3     # s between P2P target choices, as P2P
k_depth: 0.1               # cost per m of every target's distance from the goal centre
k_u: 0.02                  # cost per m/s of herder speed
init_actor: driving_herd_bc  # the driver distilled from P2P's polar driving
hidden: [64, 64, 64, 64, 64]
features: relative
