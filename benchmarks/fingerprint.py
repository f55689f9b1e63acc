"""Behaviour fingerprint: proves that a refactor changed no numbers.

Runs, from the command line as a user would,
- ``evaluate.py`` for 200 episodes at seed 3 of p2p, lama, mappo, dqn_ps, mappo_paper and mappo_scratch
  (N=2, M=5) and of ppo and dqn at ``level=driving``, and
- a short seeded ``train.py`` run of every algorithm and preset family,

then hashes each ``episodes.csv`` and the loss columns of each ``progress.csv`` and
``validation.csv`` (wall-clock columns are dropped: they differ run to run).

    python benchmarks/fingerprint.py --out outputs/fingerprint            # writes fingerprint.json
    python benchmarks/fingerprint.py --out outputs/fp2 --check benchmarks/fingerprint_reference.json

``--check`` exits 1 and names every file whose hash differs from the reference.
About 6 minutes on a 2-core CPU.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
QUIET = ["video=false", "plots=false", "progress=false"]
TIMING = {"wall_time_s", "fps", "collect_s", "update_s", "seconds"}

EVALUATIONS = {
    "p2p": ["level=selection", "controller=p2p"],
    "lama": ["level=selection", "controller=lama"],
    "mappo": ["level=selection", "controller=mappo"],
    "dqn_ps": ["level=selection", "controller=dqn_ps"],
    "mappo_paper": ["level=selection", "controller=mappo_paper"],
    "mappo_scratch": ["level=selection", "controller=mappo_scratch"],
    "ppo": ["level=driving", "controller=ppo"],
    "dqn": ["level=driving", "controller=dqn"],
}

_VAL = ["validation.episodes=8", "validation.final_episodes=8", "validation.every_frames=1000000000",
        "progress=false", "checkpoint_every_s=1e9"]
TRAININGS = {
    "ppo": ["level=driving", "algo=ppo", "algo.num_envs=64", "algo.rollout_steps=16", "algo.total_frames=3072",
            "algo.minibatch_size=256"],
    "ppo_paper": ["level=driving", "algo=ppo_paper", "algo.num_envs=4", "algo.rollout_steps=64",
                  "algo.total_frames=512", "algo.epochs=2"],
    "dqn": ["level=driving", "algo=dqn", "algo.num_envs=64", "algo.rollout_steps=8", "algo.total_frames=4096",
            "algo.warmup_frames=512", "algo.minibatch_size=128", "algo.updates_per_batch=2"],
    "dqn_paper": ["level=driving", "algo=dqn_paper", "algo.total_frames=300", "algo.warmup_frames=100"],
    "apg": ["level=herd_driving", "algo=apg", "env=training_herd", "algo.num_envs=32", "algo.total_frames=3840"],
    "mappo": ["level=selection", "algo=mappo", "algo.num_envs=32", "algo.rollout_steps=8", "algo.total_frames=768",
              "algo.minibatch_size=128", "algo.warm_start_episodes=4", "algo.warm_start_steps=20",
              "algo.critic_warmup_iterations=1"],
    # the driver the reference was recorded over (driving_ppo; the preset's own is driving_ppo_paper)
    "mappo_paper": ["level=selection", "algo=mappo_paper", "algo.num_envs=8", "algo.rollout_steps=8",
                    "algo.total_frames=192", "algo.epochs=2", "algo.driver=driving_ppo"],
    "mappo_scratch": ["level=selection", "algo=mappo_scratch", "algo.num_envs=16", "algo.rollout_steps=4",
                      "algo.total_frames=256", "algo.minibatch_size=64"],
    "dqn_ps": ["level=selection", "algo=dqn_ps", "algo.num_envs=16", "algo.rollout_steps=4",
               "algo.total_frames=512", "algo.warmup_frames=128", "algo.minibatch_size=64",
               "algo.warm_start_episodes=4", "algo.warm_start_steps=20"],
}


def table_hash(path: Path) -> str:
    """sha256 of a CSV without its wall-clock columns (and rows in file order)."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    keep = [k for k in (rows[0].keys() if rows else []) if k not in TIMING]
    text = "\n".join(",".join(r[k] for k in keep) for r in rows)
    return hashlib.sha256((",".join(keep) + "\n" + text).encode()).hexdigest()


def file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run(script: str, args: list[str], out: Path) -> None:
    cmd = [sys.executable, script, *args, f"hydra.run.dir={out}"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    print(f"  {time.perf_counter() - t0:6.1f} s  {' '.join(cmd[1:])}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "outputs" / "fingerprint")
    ap.add_argument("--check", type=Path, default=None, help="reference fingerprint.json to compare with")
    ap.add_argument("--only", nargs="*", default=None, help="subset of names, e.g. eval/p2p train/ppo")
    args = ap.parse_args()
    out: Path = args.out.resolve()
    if out.exists() and any(out.iterdir()):
        raise SystemExit(f"--out {out} is not empty: choose a new directory")
    hashes: dict[str, str] = {}
    for name, overrides in EVALUATIONS.items():
        if args.only and f"eval/{name}" not in args.only:
            continue
        d = out / "eval" / name
        run("evaluate.py", [*overrides, "baseline=null", "episodes=200", "seed=3", *QUIET], d)
        hashes[f"eval/{name}/episodes.csv"] = file_hash(d / "episodes.csv")
    for name, overrides in TRAININGS.items():
        if args.only and f"train/{name}" not in args.only:
            continue
        d = out / "train" / name
        run("train.py", [*overrides, *_VAL, "seed=5"], d)
        for table in ("progress.csv", "validation.csv"):
            hashes[f"train/{name}/{table}"] = table_hash(d / table)
    (out / "fingerprint.json").write_text(json.dumps(hashes, indent=2) + "\n")
    print(f"wrote {out / 'fingerprint.json'} ({len(hashes)} hashes)")
    if args.check:
        ref = json.loads(args.check.read_text())
        bad = [k for k in hashes if ref.get(k) != hashes[k]]
        missing = [k for k in ref if k not in hashes and not args.only]
        for k in bad:
            print(f"DIFFERS: {k}")
        for k in missing:
            print(f"MISSING: {k}")
        if bad or missing:
            raise SystemExit(1)
        print(f"identical to {args.check}: {len(hashes)} files")


if __name__ == "__main__":
    main()
