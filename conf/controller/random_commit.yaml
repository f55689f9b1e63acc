# Uniformly random target choices, each held until that target is inside the goal
# (tasks/commitment.py), over a trained driver: what a selector that learned nothing does under
# commitment. The floor a committed selector must beat.
defaults:
  - /controller_schema/random_commit@_here_
  - _self_
name: random_commit
checkpoint: driving_herd  # the driver: a shipped name or a driving policy .pt
seed: 0                   # integer >= 0: seed of the random choices
