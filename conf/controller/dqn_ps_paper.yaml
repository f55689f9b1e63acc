# Learned hierarchy: DQN-PS exactly as the paper (from scratch, 1H1T PPO driver): shepherd/pretrained/selection_dqn_paper.pt.
# checkpoint: a policy.pt written by train.py level=selection (null = the shipped one).
# decision_interval: seconds between target selections; 0 = every step (the paper's validation).
name: dqn_ps_paper
checkpoint: null
decision_interval: 0.0
