# The paper's MAPPO preset exactly as its Table A2 states (raw features, from scratch, over the
# paper's PPO driver), trained within a fixed budget: what the paper's recipe gives on this machine.
defaults:
  - /controller_schema/hierarchy@_here_
  - _self_
name: mappo_paper
checkpoint: null        # a selection policy .pt written by train.py level=selection, or a shipped name; null = selection_mappo_paper
decision_interval: 0.0  # s, >= 0: time between target selections; 0 = every step, the paper's validation protocol
driver: null            # a driving policy (shipped name or .pt) run under the selector, at the scaling levels too unless scaling_driver is set; null = the one stored with it
scaling_driver: null    # the driver at the scaling levels (those that set level.sensed_targets), where it replaces driver; null = as driver
driver_aim: null        # in (0, 1]: the fraction of rho_G a goal-aware driver (driving_herd_goal) parks at; null = by the goal's crowding
herder_separation: 0.0  # m, >= 0: no herder moves towards another nearer than this (tasks/separation.py); 0 = off, as the paper
lookahead: 0.0          # s, in [0, 2]: once gathered, the selector sees every target shifted by this much of its velocity; 0 = off, as the paper
sensed_targets: null    # integer >= 0: a set-based selector's k nearest targets (0: all); null = as it trained. An MLP selector reads what the level observes and takes null or the preset's value
sensed_herders: null    # integer >= 0: a set-based selector's k nearest other herders (0: all); null = as it trained
sensing_radius: null    # m, >= 0: a set-based selector senses only entities this near (0: no limit); null = as it trained
