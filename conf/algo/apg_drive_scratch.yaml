# A fast heuristic-free 1H1T driver: APG at level=driving from driving_ppo (the fast PPO
# preset, trained from scratch: heuristic_free in its JSON). driving_ppo reaches the goal but parks
# about 1.5 m behind its target (t* median 12.0 s, seed 0); gradients through the physics bring it
# in behind the target: t* median 4.09 s over 1000 episodes of seed 0 after 15M frames (96 s),
# where the paper's PPO preset needs 2447 s for 5.37 s. After 15M frames validation success
# wavers (98% at 21M), so the preset stops there. Not a herd driver: trained with no second
# herder and no short-range repulsion, it drives onto the point behind its target, and two
# herders on one target collide (random committed choices over it: 28%, 121 jumps per episode;
# docs/selection.md, "What did not work"). Command (outputs/train/drv_apg_scratch_s0):
# python train.py level=driving level.stop_on_target=false algo=apg_drive_scratch seed=0 validation.every_frames=3000000 validation.episodes=200 validation.workers=1 progress=false
defaults:
  - apg
  - _self_
preset: scratch
scratch: true
init_actor: driving_ppo
chooser: random
lr: 2.0e-4
total_frames: 15052800   # 735 iterations of 512 envs x 40 steps
