"""How fast a driver pushes its chosen target towards the goal, from saved evaluation trajectories.

    python evaluate.py controller=random_commit controller.checkpoint=driving_ppo baseline=null episodes=40 \
        save_trajectories=true video=false plots=false workers=1 hydra.run.dir=outputs/push/driving_ppo
    python benchmarks/push_speed.py outputs/push/driving_ppo/trajectories.npz [more.npz ...]

For every herder step with the herder within ``--near`` m of the target it chose, the chosen
target's radial speed about the goal centre (m/s; negative = towards the goal), averaged; also
the targets' goal entries and exits per episode. Padded steps past an episode's end are dropped.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def push_stats(path: Path, near: float = 3.0, goal_radius: float = 5.0) -> dict[str, float]:
    z = np.load(path)
    herders, targets, centers, selected = z["herders"], z["targets"], z["goal_center"], z["selected"]
    lengths, dt = z["lengths"], float(z["dt"])
    t = targets - centers[:, :, None]  # goal-centred [E, S+1, M, 2]
    h = herders - centers[:, :, None]
    steps = selected.shape[1]
    valid = np.arange(steps)[None, :] < lengths[:, None]  # [E, S]
    idx = selected[..., None, None].repeat(2, -1)  # [E, S, N, 1, 2]
    chosen0 = np.take_along_axis(t[:, :-1, None], idx, axis=3)[:, :, :, 0]  # [E, S, N, 2]
    chosen1 = np.take_along_axis(t[:, 1:, None], idx, axis=3)[:, :, :, 0]
    radial = (np.linalg.norm(chosen1, axis=-1) - np.linalg.norm(chosen0, axis=-1)) / dt  # [E, S, N]
    close = (np.linalg.norm(chosen0 - h[:, :-1], axis=-1) < near) & valid[..., None]
    inside = np.linalg.norm(t, axis=-1) <= goal_radius  # [E, S+1, M]
    step_ok = valid[..., None]
    entries = ((~inside[:, :-1] & inside[:, 1:]) & step_ok).sum((1, 2))
    exits = ((inside[:, :-1] & ~inside[:, 1:]) & step_ok).sum((1, 2))
    return {"radial_speed_near": float(radial[close].mean()), "entries_per_episode": float(entries.mean()),
            "exits_per_episode": float(exits.mean()), "episodes": int(len(lengths))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="+", type=Path, help="trajectories.npz files of evaluate.py save_trajectories=true")
    ap.add_argument("--near", type=float, default=3.0, help="herder-to-chosen-target distance that counts as pushing (m)")
    args = ap.parse_args()
    for p in args.paths:
        s = push_stats(p, args.near)
        print(f"{p}: {s['episodes']} episodes, chosen target's radial speed within {args.near} m: "
              f"{s['radial_speed_near']:+.2f} m/s; entries {s['entries_per_episode']:.1f}, exits "
              f"{s['exits_per_episode']:.1f} per episode")


if __name__ == "__main__":
    main()
