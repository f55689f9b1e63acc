#!/usr/bin/env bash
# The heuristic-free hierarchy (controller=mappo_scratch) trained end to end: its three
# steps one after another, each with the shipped run's seed and frame count pinned (the shipped
# runs were stopped by wall-time budgets, which depend on the machine's load):
#   1. driving_ppo_paper      the paper's PPO preset at 1H1T, seed 0             1,310,720 frames
#   2. driving_herd_scratch   APG in the herd under random committed choices     12,288,000 frames
#   3. mappo_scratch          MAPPO with commitment, no warm start, seed 1       13,099,008 decisions x envs
# Nothing of P2P or Lama runs in any step (algo.scratch=true in steps 2 and 3 checks it).
#
#   OMP_NUM_THREADS=1 bash benchmarks/scratch_pipeline.sh [out dir]   # default outputs/train/scratch_pipeline
#
# Each step's training time (validation excluded) is wall_time_s in its train_summary.json; the
# whole step, validation included, is printed here. Results and what seed 0 of step 3 gives:
# docs/selection.md, "Sixty minutes".
set -euo pipefail
out=${1:-outputs/train/scratch_pipeline}
common="validation.workers=1 progress=false"
step() {  # name, then train.py arguments
    local name=$1; shift
    local t0=$SECONDS
    python train.py "$@" $common hydra.run.dir="$out/$name"
    echo "step $name: $((SECONDS - t0)) s whole (training only: wall_time_s in $out/$name/train_summary.json)"
}
step drv level=driving algo=ppo_paper algo.total_frames=1310720 seed=0
step herd level=herd_driving algo=apg_scratch algo.init_actor="$out/drv/policy.pt" env=training_herd \
    algo.total_frames=12288000 validation.episodes=100 seed=0
step sel level=selection algo=mappo_scratch algo.driver="$out/herd/policy.pt" algo.total_frames=13099008 \
    validation.every_frames=1000000 validation.episodes=200 seed=1
python - "$out" <<'PY'
import json, sys
out = sys.argv[1]
total = 0.0
for name in ("drv", "herd", "sel"):
    s = json.load(open(f"{out}/{name}/train_summary.json"))
    total += s["wall_time_s"]
    print(f"{name}: {s['frames']:,} frames, {s['wall_time_s']:.0f} s training, stop: {s['stop_reason']}")
print(f"all three steps: {total:.0f} s training ({total / 60:.1f} min)")
PY
