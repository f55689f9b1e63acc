# Learned hierarchy: MAPPO selection (fast preset) over the herd driver, shipped in shepherd/pretrained/selection_mappo.pt.
# checkpoint: a policy.pt written by train.py level=selection (null = the shipped one).
# decision_interval: seconds between target selections; 0 = every step (the paper's validation).
name: mappo
checkpoint: null
decision_interval: 0.0
