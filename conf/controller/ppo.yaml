# A trained PPO driving policy: one herder drives one target (level=driving), or each herder
# drives the target P2P chooses for it (the selection levels). Its record,
# shepherd/pretrained/driving_ppo.json, holds the command that trained it and its validation.
defaults:
  - /controller_schema/learned@_here_
  - _self_
name: ppo
checkpoint: null  # a driving policy .pt written by train.py, or a shipped name; null = driving_ppo
