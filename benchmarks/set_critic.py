"""Seconds per forward and backward pass of the set selector's actor and critic over a minibatch
of states at a large size, with the critic pooled per herder row or once per team
(``algo.set_critic_pool``): where a MAPPO update at N=5, M=50 spends its time.

    python benchmarks/set_critic.py                          # N=5, M=50, 2048 states, the 5x50 run's widths
    python benchmarks/set_critic.py --n 10 --m 100 --states 1024

The networks are those of ``algo=mappo_set`` (set_dim 32, 2 heads, one layer, mean target keys)
with the 5x50 run's sensing (10 nearest targets, 3 nearest herders) on random goal-centred
positions (rho_0 25 m). One thread; the passes of the three networks alternate, and each figure
is the median of ``--repeats`` passes after one warm-up.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from shepherd.models.set_selection import Sensing, SetCritic, SetSelectionActor
from shepherd.tasks.base import herder_observations, observation_permutation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=5, help="herders")
    ap.add_argument("--m", type=int, default=50, help="targets")
    ap.add_argument("--states", type=int, default=2048, help="states per pass (a minibatch)")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    h, t = torch.randn(args.states, args.n, 2) * 12, torch.randn(args.states, args.m, 2) * 12
    obs = herder_observations(h, t, observation_permutation(args.n))
    nets = {"actor": SetSelectionActor(args.n, args.m, [64], 25.0, 32, 2, 1, Sensing(10, 3), "mean", 10.0),
            "critic, per herder": SetCritic([64], 25.0, 32, 2, 10.0, pool="herder"),
            "critic, team": SetCritic([64], 25.0, 32, 2, 10.0, pool="team")}
    times: dict[str, list[float]] = {k: [] for k in nets}
    for rep in range(args.repeats + 1):
        for name, net in nets.items():
            net.zero_grad()
            t0 = time.perf_counter()
            net(obs).sum().backward()
            if rep:  # the first round warms up
                times[name].append(time.perf_counter() - t0)
    print(f"N={args.n}, M={args.m}, {args.states} states, one thread, median of {args.repeats}:")
    base = statistics.median(times["critic, per herder"])
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"  {name:20s} {med:7.3f} s per forward+backward  ({med / base:5.2f} x the per-herder critic)")


if __name__ == "__main__":
    main()
