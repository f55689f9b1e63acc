#!/usr/bin/env bash
# The default hierarchy (controller=mappo) trained end to end: every layer, in order, each step
# with the shipped run's frame count pinned (wall-time budgets stop elsewhere on a faster or busier
# machine) and its seed (but step 5, which searches seeds). A finished step is skipped (a training
# run once its train_summary.json exists, a distillation or pair once its .json does), a stopped
# training run continues from its checkpoint (resume=auto), and the heuristic-free variant reuses
# the two steps the variants share.
#
#   1. drv     driving_ppo_paper: the paper's PPO preset at 1H1T, from scratch      1,310,720 frames
#   2. herd    driving_herd_scratch: APG in the herd under random committed choices 12,288,000 frames
#   3. sel     selection_mappo_set: a P2P warm start over six herd sizes and goal radii, then
#              MAPPO (set actor and critic) at N=2, M=5 over step 2's driver          1,310,720 frames
#   4. bc      driving_herd_bc: P2P's polar driving distilled into a driver
#   5. robust  driving_herd_robust: APG from step 4 under per-episode physics at +-20%
#              (sigma, zeta, beta), P2P's choices                                    12,288,000 frames
#              This fine-tuning is bimodal: some seeds collapse (the herders learn to stop; on
#              the AMD EPYC seeds 0 and 2 fell below 41% success, seed 1 reached 99.7%). The
#              step runs seeds 0, 1, 2... until one's best validation reaches ROBUST_BAR (0.99;
#              0.7 in the heuristic-free variant, which validates under random committed choices),
#              at most ROBUST_SEEDS (5) of them; robust/ (robust_free/) links to the run it keeps.
#   6. velocity driving_herd_velocity: step 5's driver given the chased target's velocity
#              (algo.features=relative_velocity, zero weights at first), APG under per-episode
#              physics at +-30%, P2P's choices; the same seed search as step 5          6,144,000 frames
#   7. goal    driving_herd_goal: P2P's driving distilled at 14 goal radii (the driver the
#              mappo preset runs at the scaling levels, scaling_driver)
#   8. pair    step 3's selector over step 6's driver, validated at nominal and +-20% physics
#              (python -m shepherd.experiment.pair): selection_mappo.pt
#
# VARIANT=heuristic_free: nothing of P2P runs in any step. Step 3 (sel_free, algo=mappo_scratch) has no warm
# start and commits to its choices (without commitment the set selector does not learn from scratch),
# steps 5 and 6 run under random committed choices (robust_free from step 2's driver, velocity_free
# from that), steps 4 and 7 do not run and the pair (pair_free) deploys with scaling_driver=null.
#
#   OMP_NUM_THREADS=1 bash benchmarks/default_pipeline.sh [out dir]        # default outputs/train/default_pipeline
#   OMP_NUM_THREADS=1 VARIANT=heuristic_free bash benchmarks/default_pipeline.sh [out dir]
#
# Each step's wall time is printed and appended to <out dir>/steps.tsv; evaluate the result with
#   python evaluate.py controller=mappo controller.checkpoint=<out>/pair/selection_mappo.pt \
#       controller.scaling_driver=<out>/goal.pt
#   python evaluate.py controller=mappo_scratch controller.checkpoint=<out>/pair_free/selection_mappo.pt   # heuristic_free
set -euo pipefail
set -f  # no globbing: the overrides hold brackets ([64])
out=${1:-outputs/train/default_pipeline}
variant=${VARIANT:-warm_started}
case $variant in warm_started|heuristic_free) ;; *)
    echo "VARIANT=$variant is not a variant: allowed warm_started, heuristic_free" >&2; exit 2;; esac
if ! [[ ${ROBUST_SEEDS:-5} =~ ^[1-9][0-9]*$ ]]; then
    echo "ROBUST_SEEDS=${ROBUST_SEEDS} is out of range: allowed an integer >= 1" >&2; exit 2; fi
if ! [[ ${ROBUST_BAR:-0.5} =~ ^(0(\.[0-9]+)?|1(\.0+)?)$ ]]; then
    echo "ROBUST_BAR=${ROBUST_BAR} is out of range: allowed a number in [0, 1]" >&2; exit 2; fi
mkdir -p "$out"
common="validation.workers=1 progress=false"
step() {  # name, the file that marks it finished (written last), then the command
    local name=$1 made=$2; shift 2
    if [ -f "$made" ]; then echo "step $name: $made exists, skipped"; return; fi
    local t0=$SECONDS
    "$@"
    printf '%s\t%s\t%s\n' "$variant" "$name" "$((SECONDS - t0))" >> "$out/steps.tsv"
    echo "step $name: $((SECONDS - t0)) s"
}
train() {  # run dir name, then train.py arguments
    local name=$1; shift
    step "$name" "$out/$name/train_summary.json" python train.py "$@" $common resume=auto hydra.run.dir="$out/$name"
}
# a collapsed run's herders stop: its validation falls far below a run that keeps learning, which
# validates above 0.99 under P2P's choices (warm_started) and at 0.75-0.81 under random committed
# choices (heuristic_free, seed 0)
robust_bar=${ROBUST_BAR:-$([ "$variant" = warm_started ] && echo 0.99 || echo 0.7)}
robust_search() {  # name, then train.py arguments: seeds 0, 1, ... until a run's best validation reaches the bar
    local name=$1; shift
    if [ -L "$out/$name" ]; then echo "step $name: $out/$name -> $(readlink "$out/$name"), skipped"; return; fi
    if [ -e "$out/$name" ]; then
        echo "step $name: $out/$name is not the link this step makes: move it away" >&2; exit 1
    fi
    local seed best
    for seed in $(seq 0 $((${ROBUST_SEEDS:-5} - 1))); do
        train "${name}_s$seed" "$@" seed="$seed"
        # prints the run's best validation; exits 0 if it reaches the bar (a NaN does not)
        if best=$(python -c "import json, sys; b = json.load(open(sys.argv[1]))['best_success']; print(b)
sys.exit(not b >= float(sys.argv[2]))" "$out/${name}_s$seed/train_summary.json" "$robust_bar"); then
            ln -sfn "${name}_s$seed" "$out/$name"
            echo "step $name: seed $seed kept (best validation $best)"
            return
        fi
        echo "step $name: seed $seed collapsed (best validation $best < $robust_bar); next seed"
    done
    echo "step $name: no seed of ${ROBUST_SEEDS:-5} reached $robust_bar" >&2
    exit 1
}
set_arch="algo.arch=set algo.set_dim=32 algo.set_heads=2 algo.set_layers=1 algo.set_hidden=[64]
algo.set_critic_hidden=[64] algo.set_target_keys=mean"
train drv level=driving algo=ppo_paper algo.total_frames=1310720 seed=0
train herd level=herd_driving algo=apg_scratch algo.init_actor="$out/drv/policy.pt" env=training_herd \
    algo.total_frames=12288000 validation.episodes=100 seed=0
robust_args="level=herd_driving env=training_herd env.perturbation.scale=0.2 env@eval_env=robust
algo.lr=5e-5 algo.k_u=0.02 algo.episode_time=60 algo.total_frames=12288000 validation.every_frames=3000000"
if [ "$variant" = warm_started ]; then
    # shellcheck disable=SC2086  # the argument lists split on purpose
    train sel level=selection algo=mappo $set_arch algo.driver="$out/herd/policy.pt" \
        "algo.warm_start_sizes=[[5,50,25,10],[5,50,25,7.5],[5,50,25,5],[10,100,35.36,14.14],[10,100,35.36,7.07]]" \
        algo.warm_start_steps=2000 algo.total_frames=1310720 seed=0 validation.every_frames=163840 \
        validation.episodes=200
    step bc "$out/bc.json" python -m shepherd.experiment.imitation --out "$out/bc.pt"
    # shellcheck disable=SC2086
    robust_search robust algo=apg algo.init_actor="$out/bc.pt" $robust_args
    # the same seed search as step 5 (seed 0 first, which the shipped driver is): a collapse shows as its validation
    robust_search velocity level=herd_driving algo=apg env=training_herd env.perturbation.scale=0.3 \
        env@eval_env=robust algo.init_actor="$out/robust/policy.pt" algo.features=relative_velocity algo.lr=2e-5 \
        algo.k_u=0.02 algo.episode_time=60 algo.total_frames=6144000 validation.every_frames=1500000
    step goal "$out/goal.json" python -m shepherd.experiment.imitation --out "$out/goal.pt" \
        --goal-radii 3 4 5 6 7 8 9 10 11 12 13 14 15 16 --aim-fraction 0.7 --samples 4000000 --steps 20000
    mkdir -p "$out/pair"
    step pair "$out/pair/selection_mappo.json" python -m shepherd.experiment.pair --selector "$out/sel/policy.pt" \
        --driver "$out/velocity/policy.pt" --out "$out/pair/selection_mappo.pt"
else
    # shellcheck disable=SC2086
    train sel_free level=selection algo=mappo_scratch algo.driver="$out/herd/policy.pt" algo.total_frames=3022848 \
        seed=1 validation.every_frames=1000000 validation.episodes=200
    # shellcheck disable=SC2086
    robust_search robust_free algo=apg_scratch algo.init_actor="$out/herd/policy.pt" $robust_args
    robust_search velocity_free level=herd_driving algo=apg_scratch env=training_herd env.perturbation.scale=0.3 \
        env@eval_env=robust algo.init_actor="$out/robust_free/policy.pt" algo.features=relative_velocity \
        algo.lr=2e-5 algo.k_u=0.02 algo.episode_time=60 algo.total_frames=6144000 validation.every_frames=1500000
    mkdir -p "$out/pair_free"
    step pair_free "$out/pair_free/selection_mappo.json" python -m shepherd.experiment.pair \
        --selector "$out/sel_free/policy.pt" --driver "$out/velocity_free/policy.pt" \
        --out "$out/pair_free/selection_mappo.pt"
fi
awk -F'\t' -v v="$variant" '$1 == v { s += $3; print "  " $2 ": " $3 " s" } END { printf "%s: %d s (%.1f min) over the steps in steps.tsv (a resumed step counts each part)\n", v, s, s / 60 }' "$out/steps.tsv"
