"""Pairwise forces of a large herd: the fused all-pairs pass against the split one, in one run.

    python benchmarks/large_herd.py                            # B = 200 at 5x50, 100 at 10x100
    python benchmarks/large_herd.py --seconds 4 --threads 1

At ``M >= SPLIT_MIN_TARGETS`` :func:`~shepherd.physics.dynamics.interaction_forces` splits the
pairs by kind and finds the target pairs within r_c by sort-and-sweep
(:func:`~shepherd.physics.dynamics._near_target_repulsion`) instead of over all (N + M)^2 pairs.
This measures a full ``dynamics_step`` (eager and compiled) both ways on gathered-herd positions
(targets uniform in the goal disk, herders on its rim), in env-steps/s, medians of 5 repeats,
and the largest difference between the two forms' target forces.
"""

from __future__ import annotations

import argparse

import torch

from shepherd.physics import PhysicsParams, dynamics
from shepherd.physics.dynamics import compiled_dynamics_step, dynamics_step
from shepherd.physics.initial import uniform_disk

from env_throughput import _rate  # noqa: E402  (same timing helper, same directory)

SIZES = ((2, 5, 5.0, 1000), (5, 50, 10.0, 200), (10, 100, 14.14, 100))  # N, M, rho_G (m), B


def bench(n: int, m: int, goal_radius: float, batch: int, seconds: float) -> dict[str, float]:
    p = PhysicsParams()
    g = torch.Generator().manual_seed(0)
    t = uniform_disk((batch, m), goal_radius, g, torch.device("cpu"))
    angle = torch.rand(batch, n, generator=g) * 2 * torch.pi
    h = (goal_radius + 2.0) * torch.stack([angle.cos(), angle.sin()], dim=-1)
    v, u = torch.zeros(batch, m, 2), torch.randn(batch, n, 2, generator=g) * 12
    out: dict[str, float] = {}
    forces = {}
    for form, threshold in (("fused", 10**9), ("split", dynamics.SPLIT_MIN_TARGETS)):
        saved, dynamics.SPLIT_MIN_TARGETS = dynamics.SPLIT_MIN_TARGETS, threshold
        try:
            forces[form] = dynamics.interaction_forces(t, h, p)[0]
            for label, fn in (("eager", dynamics_step), ("compiled", compiled_dynamics_step(dynamic=False))):
                def call(fn=fn):
                    fn(h, t, v, u, torch.randn(t.shape, generator=g), p)
                out[f"{form}, {label}"] = _rate(call, batch, seconds)
        finally:
            dynamics.SPLIT_MIN_TARGETS = saved
        torch._dynamo.reset()  # the threshold is read at trace time: compile each form afresh
    out["max |F| difference"] = float((forces["fused"] - forces["split"]).abs().max())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"dynamics_step env-steps/s, dt=0.01, gathered herd, torch threads={torch.get_num_threads()}")
    print("| N x M | B | fused eager | split eager | fused compiled | split compiled | split / fused, eager | "
          "split / fused, compiled | max force difference |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n, m, rg, b in SIZES:
        r = bench(n, m, rg, b, args.seconds)
        # at M < SPLIT_MIN_TARGETS both forms are the fused pass: the ratio is 1 by construction
        print(f"| {n} x {m} | {b} | {r['fused, eager'] / 1e3:.0f}k | {r['split, eager'] / 1e3:.0f}k | "
              f"{r['fused, compiled'] / 1e3:.0f}k | {r['split, compiled'] / 1e3:.0f}k | "
              f"{r['split, eager'] / r['fused, eager']:.2f} | {r['split, compiled'] / r['fused, compiled']:.2f} | "
              f"{r['max |F| difference']:.1e} |")


if __name__ == "__main__":
    main()
