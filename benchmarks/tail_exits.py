"""How failed episodes lose their herd: read one ``evaluate.py ... save_trajectories=true`` run and
print, over its failed episodes, the fraction of time every target was inside the goal, how far
the nearest herder was when a target left it, and how often some herder had that target selected.

    python evaluate.py env.physics.sigma=4.0 env.physics.zeta=2.1 env.physics.beta=42 episodes=100 seed=7 \\
        baseline=null controller=mappo save_trajectories=true video=false \\
        plots=false hydra.run.dir=outputs/tail_B
    python benchmarks/tail_exits.py outputs/tail_B

(docs/notes/measurements.md, "Robustness", the selector's lookahead.) A static goal is assumed, as in every
level except ``level=tracking``: the goal centre is read from the run's trajectories anyway.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="an evaluate.py run directory with trajectories.npz and episodes.csv")
    ap.add_argument("--goal-radius", type=float, default=5.0, help="rho_G (m), as the run's level.goal_radius")
    args = ap.parse_args()
    for name in ("trajectories.npz", "episodes.csv"):
        if not (args.run / name).is_file():
            raise SystemExit(f"{args.run / name} is missing: run evaluate.py with save_trajectories=true and "
                             f"baseline=null (one controller, files at the top of the run directory)")
    d = np.load(args.run / "trajectories.npz")
    herders, targets, center = d["herders"], d["targets"], d["goal_center"]
    selected, lengths = d["selected"], d["lengths"]
    with open(args.run / "episodes.csv") as f:
        failed = [int(row["episode"]) for row in csv.DictReader(f) if row["success"] == "0"]
    print(f"{len(failed)} of {len(lengths)} episodes failed")
    if not failed:
        return
    inside_time, nearest, chased = [], [], []
    for e in failed:
        n = int(lengths[e]) + 1
        dist = np.linalg.norm(targets[e, :n] - center[e, :n, None], axis=-1)  # [K, M] (m)
        inside = dist <= args.goal_radius  # as chi counts: |T - c| <= rho_G
        inside_time.append(inside.all(axis=-1).mean())
        exits = np.argwhere(inside[:-1] & ~inside[1:])  # (step, target) of every exit
        if len(exits):
            k, m = exits[:, 0], exits[:, 1]
            gap = np.linalg.norm(herders[e, k] - targets[e, k, m][:, None], axis=-1).min(axis=-1)
            nearest.append(np.median(gap))
            chased.append((selected[e, k] == m[:, None]).any(axis=-1).mean())
    q = np.asarray(inside_time)
    print(f"time with every target inside: {q.min():.2f} to {q.max():.2f} of the episode (median {np.median(q):.2f})")
    if nearest:
        print(f"nearest herder when a target leaves (median per episode): {min(nearest):.1f} to {max(nearest):.1f} m")
        print(f"exits of a target some herder had selected: {min(chased):.2f} to {max(chased):.2f} "
              f"(mean {np.mean(chased):.2f})")


if __name__ == "__main__":
    main()
