"""A change's cost and bits against a git ref, both measured in one run on this machine.

    python benchmarks/rollout_ab.py --ref HEAD~3                  # mappo and p2p, 1000 episodes, 3 rounds
    python benchmarks/rollout_ab.py --ref main --controllers mappo --episodes 200 --rounds 5

Each round evaluates every controller (``evaluate_controller`` at N=2, M=5, seed 0, one worker,
one thread) at ``--ref`` (a temporary ``git worktree`` on ``PYTHONPATH``) and at the working tree,
each in a fresh interpreter, the two alternating. It prints each side's median CPU seconds over
the rounds, their ratio (working tree over ref), and whether every episode's metrics are the same
to the bit (a hash of the per-episode table). Shared machines drift by +-30% within minutes:
alternating rounds and CPU time keep the ratio where the absolute times do not hold.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# one rollout in a fresh interpreter: prints {"cpu": s, "wall": s, "hash": md5 of the per-episode table}
CHILD = """
import hashlib, json, sys, time
import torch
from shepherd.experiment.allocator import keep_freed_memory
from shepherd.controllers import controller_config, make_controller
from shepherd.physics import ScenarioParams
from shepherd.experiment.evaluation import evaluate_controller
keep_freed_memory(); torch.set_num_threads(1)
name, episodes = sys.argv[1], int(sys.argv[2])
scenario = ScenarioParams()
ctrl = make_controller(controller_config(name, "controller"), scenario, "controller")
t0, c0 = time.perf_counter(), time.process_time()
res = evaluate_controller(ctrl, scenario, episodes, 0, progress=False, name=name, workers=1)
cpu, wall = time.process_time() - c0, time.perf_counter() - t0
table = b"".join(k.encode() + torch.as_tensor(v).numpy().tobytes() for k, v in sorted(res.per_episode.items()))
print(json.dumps({"cpu": cpu, "wall": wall, "hash": hashlib.md5(table).hexdigest()}))
"""


def rollout(tree: Path, name: str, episodes: int) -> dict:
    """One rollout of controller ``name`` with the package of ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD, name, str(episodes)], cwd=tree, env=env, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ref", required=True, help="the git commit, branch or tag to compare with")
    ap.add_argument("--controllers", nargs="+", default=["mappo", "p2p"], help="registered controller names")
    ap.add_argument("--episodes", type=int, default=1000, help="episodes per rollout (default 1000)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds (default 3)")
    args = ap.parse_args()
    if args.episodes < 1 or args.rounds < 1:
        ap.error(f"--episodes={args.episodes} and --rounds={args.rounds}: allowed integers >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        ref_tree = Path(tmp) / "ref"
        made = subprocess.run(["git", "worktree", "add", "--detach", str(ref_tree), args.ref], cwd=ROOT,
                              capture_output=True, text=True)
        if made.returncode:
            ap.error(f"--ref={args.ref!r}: {made.stderr.strip()}: allowed a commit of this repository")
        try:
            runs: dict[tuple[str, str], list[dict]] = {}
            for r in range(args.rounds):
                for name in args.controllers:
                    for side, tree in (("ref", ref_tree), ("tree", ROOT)):
                        runs.setdefault((name, side), []).append(rollout(tree, name, args.episodes))
                print(f"round {r + 1} of {args.rounds} done", file=sys.stderr)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(ref_tree)], cwd=ROOT, capture_output=True)
    print(f"| controller | CPU s at {args.ref} | CPU s here | ratio | same bits |")
    print("|---|---|---|---|---|")
    for name in args.controllers:
        ref, here = runs[name, "ref"], runs[name, "tree"]
        a, b = (statistics.median(x["cpu"] for x in side) for side in (ref, here))
        same = len({x["hash"] for x in ref + here}) == 1
        print(f"| {name} | {a:.2f} | {b:.2f} | {b / a:.3f} | {'yes' if same else 'NO'} |")


if __name__ == "__main__":
    main()
