# The heuristic-free hierarchy: the default's recipe with no warm start, no distilled driver and no heuristic labels
# anywhere in training (VARIANT=heuristic_free bash benchmarks/default_pipeline.sh trains it end to end): the set
# selector with commitment over driving_herd_velocity_free, the APG driver that reads the chased target's velocity,
# tuned under per-episode physics at +-30% and random committed choices.
defaults:
  - /controller_schema/hierarchy@_here_
  - _self_
name: mappo_scratch
checkpoint: null        # a selection policy .pt written by train.py level=selection, or a shipped name; null = selection_mappo_scratch
decision_interval: 0.05 # s, >= 0: time between target selections; 0 = every step, the paper's validation protocol | here 0.05: as the default; a committed herder keeps its target between decisions, and at 300 episodes (seed 7) success and t* matched every step's within noise at a fifth of the selector's cost
driver: null            # a driving policy (shipped name or .pt) run under the selector, at the scaling levels too unless scaling_driver is set; null = the one stored with it
scaling_driver: null    # the driver at the scaling levels (those that set level.sensed_targets), where it replaces driver; null = as driver | here null: the goal-aware driver is distilled from P2P
driver_aim: null        # in (0, 1]: the fraction of rho_G a goal-aware driver (driving_herd_goal) parks at; null = by the goal's crowding
herder_separation: 1.0  # m, >= 0: no herder moves towards another nearer than this (tasks/separation.py); 0 = off, as the paper | here 1.0: as the default
lookahead: 0.0          # s, in [0, 2]: once gathered, the selector sees every target shifted by this much of its velocity; 0 = off, as the paper
sensed_targets: null    # integer >= 0: a set-based selector's k nearest targets (0: all); null = as it trained. An MLP selector reads what the level observes and takes null or the preset's value | here null: every target, as it trained; a selector trained with commitment refuses fewer than M (docs/selection.md)
sensed_herders: null    # integer >= 0: a set-based selector's k nearest other herders (0: all); null = as it trained
sensing_radius: null    # m, >= 0: a set-based selector senses only entities this near (0: no limit); null = as it trained
