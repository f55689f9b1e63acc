"""How closely each shipped driver reproduces P2P's polar driving at the goal of each size preset:
the mean squared velocity error ((m/s)^2) over synthetic (H, T) pairs drawn where a driver is used
(``experiment.imitation.driving_pairs``), against P2P's label at the true goal and at
``--aim-fraction`` of it (what ``driving_herd_goal`` was distilled on), and on the pairs whose
target is already inside the goal (where P2P parks instead of pushing).

    python benchmarks/driver_goal_fit.py
    python benchmarks/driver_goal_fit.py --drivers driving_herd_bc driving_herd_goal --pairs 200000

A driver that does not read the goal radius learned the 2x5 goal (rho_G 5 m): at 5x50 (10 m) and
10x100 (14.14 m) it pushes targets that are already inside. The presets are those of
``level=selection``, ``level=scaling`` and ``level=scaling_10x100``.
"""

from __future__ import annotations

import argparse
import dataclasses

import torch

from shepherd.experiment.imitation import driving_pairs, polar_driving_labels
from shepherd.physics.simulator import PhysicsParams, ScenarioParams
from shepherd.policy_io import load_driving_policy, resolve_policy

PRESETS = {"2x5": (2, 5, 25.0, 5.0), "5x50": (5, 50, 25.0, 10.0), "10x100": (10, 100, 35.36, 14.14)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drivers", nargs="+", default=["driving_herd_bc", "driving_herd", "driving_herd_scratch",
                                                      "driving_herd_goal"])
    ap.add_argument("--pairs", type=int, default=200_000, help="(H, T) pairs per preset")
    ap.add_argument("--aim-fraction", type=float, default=0.7)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    drivers = {name: load_driving_policy(resolve_policy(name, key="--drivers", prefix="driving_"))
               for name in args.drivers}
    print(f"MSE (m/s)^2 against P2P's polar driving, {args.pairs} pairs per preset, seed {args.seed}")
    print(f"{'driver':24s} {'preset':7s} {'at rho_G':>9s} {'inside':>9s} {f'at {args.aim_fraction:g} rho_G':>13s}")
    for preset, (n, m, r0, rg) in PRESETS.items():
        sc = ScenarioParams(n_herders=n, n_targets=m, physics=PhysicsParams(), start_radius=r0, goal_radius=rg)
        g = torch.Generator().manual_seed(args.seed)
        h, t = driving_pairs(args.pairs, sc, g)
        true = polar_driving_labels(h, t, sc)
        aimed = polar_driving_labels(h, t, dataclasses.replace(sc, goal_radius=args.aim_fraction * rg))
        inside = t.norm(dim=-1) < rg
        for name, policy in drivers.items():
            with torch.no_grad():
                # P2P's labels do not depend on the target's velocity: a velocity-aware driver sees it at rest
                u = policy(h, t, rg, torch.zeros_like(t) if policy.reads_velocity else None)
            err, err_aim = (u - true).square().mean(-1), (u - aimed).square().mean(-1)
            print(f"{name:24s} {preset:7s} {err.mean():9.3f} {err[inside].mean():9.3f} {err_aim.mean():13.3f}")


if __name__ == "__main__":
    main()
