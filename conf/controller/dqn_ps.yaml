# Learned hierarchy: DQN with parameter sharing (fast preset) over the herd driver, shipped in shepherd/pretrained/selection_dqn.pt.
# checkpoint: a policy.pt written by train.py level=selection (null = the shipped one).
# decision_interval: seconds between target selections; 0 = every step (the paper's validation).
name: dqn_ps
checkpoint: null
decision_interval: 0.0
