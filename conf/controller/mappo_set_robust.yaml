# The set-based selector over the goal-aware distilled driver at every size, its herders kept apart
# and its selector looking ahead once the herd is gathered: the most robust hierarchy measured under
# env=robust (docs/results.md), slower than mappo_set on nominal physics. The lookahead lets the
# selector turn to a target that is leaving the goal before it has left, which is what fails in
# the low-damping tail. Nothing retrained.
defaults:
  - /controller_schema/hierarchy@_here_
  - _self_
name: mappo_set_robust
checkpoint: null                   # a selection policy .pt written by train.py level=selection, or a shipped name; null = selection_mappo_set
decision_interval: 0.05            # s, >= 0: time between target selections; 0 = every step, the paper's validation protocol | here 0.05: as mappo_set
driver: driving_herd_goal          # a driving policy (shipped name or .pt) run under the selector at every level; null = the one stored with it | here driving_herd_goal at every size: P2P-style driving that parks inside the goal
scaling_driver: driving_herd_goal  # the driver at the scaling levels only (those that set level.sensed_targets), unless driver is set; null = the stored one | here driving_herd_goal (driver wins where set)
driver_aim: null                   # in (0, 1]: the fraction of rho_G a goal-aware driver (driving_herd_goal) parks at; null = by the goal's crowding
herder_separation: 2.0             # m, >= 0: no herder moves towards another nearer than this (tasks/separation.py); 0 = off, as the paper | here 2.0: stops the two herders' fight over one push point
lookahead: 0.25                    # s, in [0, 2]: once gathered, the selector sees every target shifted by this much of its velocity; 0 = off, as the paper | here 0.25: about 1/zeta, how long a target keeps its velocity at nominal zeta
sensed_targets: 10                 # integer >= 0: a set-based selector's k nearest targets (0: all); null = as it trained. An MLP selector takes null only | here 10: as mappo_set
sensed_herders: 3                  # integer >= 0: a set-based selector's k nearest other herders (0: all); null = as it trained | here 3: as mappo_set
sensing_radius: null               # m, >= 0: a set-based selector senses only entities this near (0: no limit); null = as it trained
