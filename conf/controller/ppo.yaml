# Trained PPO driving policy; null = the one shipped in shepherd/pretrained/driving_ppo.pt.
# With several targets, each herder's target comes from P2P selection.
name: ppo
checkpoint: null
