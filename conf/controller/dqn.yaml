# Trained DQN driving policy; null = the one shipped in shepherd/pretrained/driving_dqn.pt.
name: dqn
checkpoint: null
