# The shipped hierarchy, the default of evaluate.py (selection_mappo): the size-agnostic set
# selector (one set of weights for any N herders and M targets) over driving_herd_velocity, the APG
# driver that reads the chased target's velocity, tuned under per-episode physics at +-30%
# (python -m shepherd.experiment.pair made the file). At the scaling levels it drives with the
# goal-aware distilled driver, which reads rho_G (the APG tuning pushes from close behind a target,
# which among 50 or 100 targets makes the herders collide), keeps herders apart and senses its
# nearest entities (docs/scaling.md).
defaults:
  - /controller_schema/hierarchy@_here_
  - _self_
name: mappo
checkpoint: null                   # a selection policy .pt written by train.py level=selection, or a shipped name; null = selection_mappo
decision_interval: 0.05            # s, >= 0: time between target selections; 0 = every step, the paper's validation protocol | here 0.05: five 0.01 s steps; the same results as every step at N=2, M=5, a fifth of the selector's cost
driver: null                       # a driving policy (shipped name or .pt) run under the selector, at the scaling levels too unless scaling_driver is set; null = the one stored with it
scaling_driver: driving_herd_goal  # the driver at the scaling levels (those that set level.sensed_targets), where it replaces driver; null = as driver | here driving_herd_goal: reads rho_G, so it parks inside a large goal instead of pushing
driver_aim: null                   # in (0, 1]: the fraction of rho_G a goal-aware driver (driving_herd_goal) parks at; null = by the goal's crowding
herder_separation: 1.0             # m, >= 0: no herder moves towards another nearer than this (tasks/separation.py); 0 = off, as the paper | here 1.0: stops two herders fighting over one push point among many targets
lookahead: 0.0                     # s, in [0, 2]: once gathered, the selector sees every target shifted by this much of its velocity; 0 = off, as the paper
sensed_targets: 10                 # integer >= 0: a set-based selector's k nearest targets (0: all); null = as it trained. An MLP selector reads what the level observes and takes null or the preset's value | here 10: the nearest targets; at N=2, M=5 that is every target, so results there are the policy's as trained
sensed_herders: 3                  # integer >= 0: a set-based selector's k nearest other herders (0: all); null = as it trained | here 3: the nearest other herders
sensing_radius: null               # m, >= 0: a set-based selector senses only entities this near (0: no limit); null = as it trained
