# The size-agnostic (set-based) selector: one set of weights for any N herders and M targets.
# At the scaling levels it drives with the goal-aware distilled driver, which reads rho_G (the stored
# driver was trained at rho_G = 5 m and pushes targets already inside a larger goal), parks by the
# goal's crowding, keeps herders apart and senses its nearest entities (docs/scaling.md).
defaults:
  - /controller_schema/hierarchy@_here_
  - _self_
name: mappo_set
checkpoint: null                   # a selection policy .pt written by train.py level=selection, or a shipped name; null = selection_mappo_set
decision_interval: 0.05            # s, >= 0: time between target selections; 0 = every step, the paper's validation protocol | here 0.05: five 0.01 s steps; most of the gain of deciding every step at a fraction of its wall time
driver: null                       # a driving policy (shipped name or .pt) run under the selector at every level; null = the one stored with it
scaling_driver: driving_herd_goal  # the driver at the scaling levels only (those that set level.sensed_targets), unless driver is set; null = the stored one | here driving_herd_goal: reads rho_G, so it parks inside a large goal instead of pushing
driver_aim: null                   # in (0, 1]: the fraction of rho_G a goal-aware driver (driving_herd_goal) parks at; null = by the goal's crowding
herder_separation: 1.0             # m, >= 0: no herder moves towards another nearer than this (tasks/separation.py); 0 = off, as the paper | here 1.0: stops two herders fighting over one push point among many targets
lookahead: 0.0                     # s, in [0, 2]: once gathered, the selector sees every target shifted by this much of its velocity; 0 = off, as the paper
sensed_targets: 10                 # integer >= 0: a set-based selector's k nearest targets (0: all); null = as it trained. An MLP selector takes null only | here 10: the nearest targets; at N=2, M=5 that is every target, so results there are the policy's as trained
sensed_herders: 3                  # integer >= 0: a set-based selector's k nearest other herders (0: all); null = as it trained | here 3: the nearest other herders
sensing_radius: null               # m, >= 0: a set-based selector senses only entities this near (0: no limit); null = as it trained
