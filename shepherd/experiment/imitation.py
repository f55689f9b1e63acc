"""Warm starts by behaviour cloning the P2P heuristic (Auletta et al. 2022).

Both layers of the hierarchy can start from the heuristic before reinforcement learning
fine-tunes them (docs/selection.md says what each warm start bought):

- the driver imitates P2P's polar driving, which is a function of exactly the driver's input
  ``(H, T)`` (goal-centred, m): labels are drawn for synthetic pairs, no rollouts needed;
- the selector imitates P2P's choice (the farthest target in the herder's angular sector),
  which is a function of the herder's own observation ``[H_j, H_others, T_1..T_M]``: states come
  from P2P rollouts so that the states the hierarchy meets are covered.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor, nn

from shepherd.controllers import P2PController, p2p_targets, polar_driving
from shepherd.envs import ShepherdEnv
from shepherd.physics.initial import uniform_disk
from shepherd.physics.simulator import ScenarioParams

polar_driving_labels = polar_driving  # P2P's velocity for (H, T): the driver's imitation label


def driving_pairs(n: int, scenario: ScenarioParams, generator: torch.Generator) -> tuple[Tensor, Tensor]:
    """``n`` synthetic ``(H, T)`` pairs covering where a driver is used: targets in and around the
    start disk and the goal, herders anywhere near them (m)."""
    r0, rg = scenario.start_radius, scenario.goal_radius
    near = torch.rand(n, generator=generator) < 0.4
    t = torch.where(near.unsqueeze(-1), uniform_disk((n,), rg + 3.0, generator),
                    uniform_disk((n,), 1.4 * r0, generator))
    close = torch.rand(n, generator=generator) < 0.5
    offset = torch.where(close.unsqueeze(-1), uniform_disk((n,), 5.0, generator), uniform_disk((n,), 2.0 * r0, generator))
    return t + offset, t


def optimise(net: nn.Module, step_loss, steps: int, lr: float = 1e-3) -> list[float]:
    """Minimise ``step_loss(i)`` (the loss of step ``i``, a scalar tensor) for ``steps`` Adam steps with
    a cosine schedule; the loss every 100 steps and at the last."""
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    history = []
    for i in range(steps):
        loss = step_loss(i)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        if i % 100 == 0 or i == steps - 1:
            history.append(float(loss.detach()))
    return history


def fit(net: nn.Module, loss_fn, n_samples: int, sample, steps: int, batch: int = 4096, lr: float = 1e-3,
        generator: torch.Generator | None = None) -> list[float]:
    """Minimise ``loss_fn(net, *sample(batch))`` for ``steps`` Adam steps with a cosine schedule."""
    data = sample(n_samples)

    def step_loss(i: int) -> Tensor:
        idx = torch.randint(0, n_samples, (batch,), generator=generator)
        return loss_fn(net, *(d[idx] for d in data))

    return optimise(net, step_loss, steps, lr)


def driving_goal_scenarios(scenario: ScenarioParams, goal_radii: Sequence[float]) -> list[ScenarioParams]:
    """``scenario`` at each goal radius of ``goal_radii`` (m), the start radius widened to
    ``max(rho_0, 2.5 rho_G)``: the ratio of the scaling presets (5x50: 25/10 m, 10x100: 35.4/14.1 m), so
    the pairs cover the targets a driver meets at that goal."""
    return [dataclasses.replace(scenario, goal_radius=float(rg), start_radius=max(scenario.start_radius, 2.5 * float(rg)))
            for rg in goal_radii]


def distill_driver(actor: nn.Module, scenario: ScenarioParams, *, samples: int = 2_000_000, steps: int = 3000,
                   seed: int = 0, goal_radii: Sequence[float] | None = None, aim_fraction: float = 1.0) -> list[float]:
    """Fit ``actor.mean((H, T))`` (a :class:`GaussianDrivingActor`) to P2P's polar driving, in place.

    With ``goal_radii`` (m; the actor's features must be goal-aware) the pairs are split evenly among
    :func:`driving_goal_scenarios`, each labelled at its own goal, and the actor reads each pair's radius.
    ``aim_fraction`` in (0, 1]: the labels are P2P's driving for a goal of ``aim_fraction * rho_G``
    (pushing targets that deep and parking there) while the actor is told the true ``rho_G``; P2P's
    own parking at the rim lets 50 targets leak out of a 10 m goal (docs/scaling.md).
    The loss is the mean squared velocity error over both components, in (m/s)^2.
    """
    g = torch.Generator().manual_seed(seed)
    scenarios = driving_goal_scenarios(scenario, goal_radii) if goal_radii else [scenario]
    if goal_radii and not actor.features.goal_aware:
        raise ValueError(f"goal_radii={list(goal_radii)} needs a goal-aware driver: allowed features='relative_goal'")
    if not 0.0 < aim_fraction <= 1.0:
        raise ValueError(f"aim_fraction={aim_fraction} is out of range: allowed (0, 1]")

    def sample(n):
        obs, labels, radii = [], [], []
        for k, sc in enumerate(scenarios):
            h, t = driving_pairs(n // len(scenarios) + (k < n % len(scenarios)), sc, g)
            obs.append(torch.cat([h, t], dim=-1))
            labels.append(polar_driving_labels(h, t, dataclasses.replace(sc, goal_radius=aim_fraction * sc.goal_radius)))
            radii.append(torch.full((h.shape[0],), sc.goal_radius))
        return torch.cat(obs), torch.cat(labels), torch.cat(radii)

    def loss_fn(net, obs, u, rg):
        return (net.mean(obs, rg if goal_radii else None) - u).square().mean()

    return fit(actor, loss_fn, samples, sample, steps, generator=g)


@torch.no_grad()
def p2p_selection_states(scenario: ScenarioParams, episodes: int, seed: int, every: int = 5,
                         max_steps: int | None = None) -> tuple[Tensor, Tensor]:
    """Observations ``[S, N, 2(N+M)]`` and P2P choices ``[S, N]`` from P2P rollouts.

    States are kept every ``every`` steps while an episode runs; an empty sector (P2P's ``-1``)
    is labelled with the farthest target overall, which is where P2P's fallback (the herd's
    centre of mass) leads.
    """
    env = ShepherdEnv(scenario, episodes, seed=seed)
    ctrl = P2PController(scenario)
    td = env.reset()
    obs, labels = [], []
    steps = max_steps or scenario.horizon_steps
    alive = torch.ones(episodes, dtype=torch.bool)
    for k in range(steps):
        td = ctrl(td)
        if k % every == 0:
            center = td["goal_center"].unsqueeze(-2)
            targets = td["target_pos"] - center
            sel = p2p_targets(ctrl, td["herder_pos"] - center, targets)
            obs.append(td[("herders", "observation")][alive])
            labels.append(sel[alive])
        td = env.step(td)["next"]
        alive = alive & ~td["done"].squeeze(-1)
        if not bool(alive.any()):
            break
    return torch.cat(obs), torch.cat(labels)


def distill_selector(logits_fn: nn.Module, obs: Tensor, labels: Tensor, *, steps: int = 3000, seed: int = 0,
                     batch: int = 4096, lr: float = 1e-3) -> list[float]:
    """Fit the selection logits ``logits_fn(obs) [S, N, M]`` to P2P's choices by cross-entropy (nats)."""
    g = torch.Generator().manual_seed(seed)

    def loss_fn(net, o, y):
        logits = net(o)
        return nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), y.reshape(-1))

    return fit(logits_fn, loss_fn, obs.shape[0], lambda n: (obs, labels), steps, batch=batch, lr=lr, generator=g)


@dataclasses.dataclass
class SizeStates:
    """P2P's states at one size (``scenario``: its N, M, rho_0, rho_G): observations
    ``[S, N, 2(N+M)]`` and labels ``[S, N]``."""

    scenario: ScenarioParams
    obs: Tensor
    labels: Tensor

    @property
    def name(self) -> str:
        return f"{self.scenario.n_herders}x{self.scenario.n_targets}_rhoG{self.scenario.goal_radius:g}"


def distill_mixed(net: nn.Module, data: list[SizeStates], *, steps: int, seed: int = 0, batch: int = 4096,
                  lr: float = 1e-3) -> list[float]:
    """Fit a size-agnostic selector (``net.goal_radius`` is set per size) to P2P's choices at several
    sizes: step i draws from size ``i % len(data)``, ``batch`` states at the first size and, at the
    others, as many herder-target pairs (``batch * N_0 M_0 / (N M)`` states, at least 64), so every
    size weighs the same and no step costs more than another. Cross-entropy (nats) per step."""
    g = torch.Generator().manual_seed(seed)
    base = data[0].scenario.n_herders * data[0].scenario.n_targets
    sizes = [max(64, batch * base // (d.scenario.n_herders * d.scenario.n_targets)) for d in data]

    def step_loss(i: int) -> Tensor:
        d, b = data[i % len(data)], sizes[i % len(data)]
        idx = torch.randint(0, d.obs.shape[0], (b,), generator=g)
        net.goal_radius = d.scenario.goal_radius
        logits = net(d.obs[idx])
        return nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), d.labels[idx].reshape(-1))

    return optimise(net, step_loss, steps, lr)


def warm_start_scenarios(scenario: ScenarioParams, sizes: list) -> list[ScenarioParams]:
    """The level's ``scenario`` and one per ``[N, M, rho_0, rho_G]`` of ``sizes``, each with twice the
    level's horizon (300 s from the selection level's 150 s, as level=scaling doubles it)."""
    extra = [dataclasses.replace(scenario, n_herders=int(n), n_targets=int(m), start_radius=float(r0),
                                 goal_radius=float(rg), horizon=2.0 * scenario.horizon, sensed_targets=0)
             for n, m, r0, rg in (list(s) for s in sizes)]
    return [scenario, *extra]


def warm_start_selector(learner, scenario: ScenarioParams, algo_cfg, seed: int) -> dict[str, Any]:
    """Behaviour-clone P2P's choices into ``learner.warm_start_net()`` (a selection learner) from
    ``algo_cfg.warm_start_episodes`` P2P rollouts on ``scenario`` (and, with ``algo_cfg.warm_start_sizes``,
    fewer at each larger size: ``episodes // r``, at least 8, a state every ``5 r`` steps, with
    ``r = round(M / M_0)``);
    returns what ``warm_start.json`` records."""
    t0 = time.perf_counter()
    scenarios = warm_start_scenarios(scenario, list(getattr(algo_cfg, "warm_start_sizes", None) or []))
    net = learner.warm_start_net()

    def tell(sc: ScenarioParams) -> None:  # a set actor reads the goal radius of the states it scores
        if hasattr(net, "goal_radius"):
            net.goal_radius = sc.goal_radius

    episodes, m0 = int(algo_cfg.warm_start_episodes), scenario.n_targets
    data = []
    for k, sc in enumerate(scenarios):
        ratio = max(1, round(sc.n_targets / m0))
        obs, labels = p2p_selection_states(sc, max(8, episodes // ratio) if k else episodes, seed=seed + 17 + k,
                                           every=5 * ratio)
        obs, labels = obs.to(learner.device), labels.to(learner.device)
        tell(sc)
        labels = learner.warm_start_labels(obs, labels)  # the same tensor unless the network senses fewer targets
        data.append(SizeStates(sc, obs, labels))
    if len(data) == 1:
        history = distill_selector(net, data[0].obs, data[0].labels, steps=int(algo_cfg.warm_start_steps), seed=seed)
    else:
        history = distill_mixed(net, data, steps=int(algo_cfg.warm_start_steps), seed=seed)
    hits = {}
    for d in data:
        tell(d.scenario)
        hits[d.name] = agreement(net, d.obs, d.labels)
    tell(scenario)  # back to the level it trains on
    learner.after_warm_start()
    info = {"states": int(data[0].obs.shape[0]), "final_cross_entropy": history[-1],
            "agreement_with_p2p": hits[data[0].name], "seconds": time.perf_counter() - t0}
    if len(data) > 1:
        info["sizes"] = {d.name: {"states": int(d.obs.shape[0]), "start_radius": d.scenario.start_radius,
                                  "goal_radius": d.scenario.goal_radius, "agreement_with_p2p": hits[d.name]}
                         for d in data}
    return info


def agreement(logits_fn: nn.Module, obs: Tensor, labels: Tensor) -> float:
    """Fraction of herder decisions where the argmax equals P2P's choice."""
    with torch.no_grad():  # in chunks, so that a large network's activations over every state never coexist
        hits = sum(int((logits_fn(o).argmax(dim=-1) == y).sum()) for o, y in zip(obs.split(16384), labels.split(16384)))
        return hits / labels.numel()


__all__ = ["optimise", "fit", "polar_driving_labels", "driving_pairs", "driving_goal_scenarios", "distill_driver",
           "p2p_selection_states", "distill_selector", "SizeStates", "distill_mixed", "warm_start_scenarios", "agreement",
           "warm_start_selector", "make_herd_driver"]


def make_herd_driver(out: str, *, steps: int = 3000, seed: int = 0, episodes: int = 1000,
                     overwrite_shipped: bool = False, goal_radii: Sequence[float] | None = None,
                     samples: int = 2_000_000, aim_fraction: float = 1.0) -> dict:
    """Distill P2P's polar driving into the PPO driver network and write it as a shipped driver.

    With ``goal_radii`` (m) the driver is goal-aware (``features="relative_goal"``) and learns P2P's
    driving at every one of those goals, aiming ``aim_fraction`` of the way out (:func:`distill_driver`).
    The JSON beside the ``.pt`` records the command and the validation of P2P selection over this
    driver at N = 2, M = 5 (validation physics, seed 0).
    """
    import sys
    from pathlib import Path

    from omegaconf import OmegaConf

    from shepherd.controllers import DrivingController
    from shepherd.experiment.evaluation import evaluate_controller
    from shepherd.experiment.report import metrics_json
    from shepherd.experiment.run_info import json_safe, run_info
    from shepherd.models.driving import DrivingFeatures, DrivingPolicy, GaussianDrivingActor
    from shepherd.physics.dynamics import PhysicsParams
    from shepherd.policy_io import save_driving_policy, write_json

    torch.manual_seed(seed)
    scenario = ScenarioParams(n_herders=2, n_targets=5, physics=PhysicsParams())
    features = "relative_goal" if goal_radii else "relative"
    arch = {"hidden": [64] * 5, "features": features, "v_h": scenario.physics.v_h,
            "feature_scale": scenario.start_radius, "bins": 5}
    if goal_radii:  # what controllers/aim.py needs to move the driver's aim with the same weights
        arch.update(aim_fraction=float(aim_fraction), goal_radii_m=[float(min(goal_radii)), float(max(goal_radii))])
    actor = GaussianDrivingActor(arch["hidden"], arch["v_h"], DrivingFeatures(features, scenario.start_radius))
    history = distill_driver(actor, scenario, steps=steps, seed=seed, goal_radii=goal_radii, samples=samples,
                             aim_fraction=aim_fraction)
    policy = DrivingPolicy("ppo", actor.eval())
    path = save_driving_policy(policy, arch, out, overwrite_shipped=overwrite_shipped)
    res = evaluate_controller(DrivingController(scenario, policy, "herd_driver"), scenario, episodes, 0, progress=False)
    meta = {"algo": "ppo", "preset": "distilled from P2P polar driving", "arch": arch,
            "made_by": ["python -m shepherd.experiment.imitation " + " ".join(sys.argv[1:])],  # a list, as every JSON
            "distill_mse_m2_s2": history[-1], "validation_p2p_selection_n2_m5": metrics_json(res),
            **({"goal_radii_m": [float(r) for r in goal_radii], "aim_fraction": aim_fraction} if goal_radii else {}),
            **{k: v for k, v in run_info(OmegaConf.create({"seed": seed})).items() if k != "config"}}
    write_json(Path(path).with_suffix(".json"), json_safe(meta), overwrite_shipped=overwrite_shipped)
    return meta


def parser() -> argparse.ArgumentParser:
    from shepherd.experiment.hydra_setup import OneLineParser

    ap = OneLineParser(prog="python -m shepherd.experiment.imitation",
                       description="Distill P2P's polar driving into a driver network (warm start).")
    ap.add_argument("--out", required=True, help="the .pt to write, e.g. outputs/driving_herd_bc.pt")
    ap.add_argument("--overwrite-shipped", action="store_true", help="allow writing under shepherd/pretrained")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--samples", type=int, default=2_000_000, help="synthetic (H, T) pairs drawn once")
    ap.add_argument("--goal-radii", type=float, nargs="+", default=None, metavar="RHO_G",
                    help="goal radii (m) to distill at: a goal-aware driver (features=relative_goal)")
    ap.add_argument("--aim-fraction", type=float, default=1.0,
                    help="label with P2P's driving for a goal this fraction of rho_G, in (0, 1] (with --goal-radii)")
    return ap


def check_arguments(args: argparse.Namespace) -> None:
    """Raise ``ConfigError`` (or the guard's ``ShippedWriteError``) for arguments :func:`main` cannot
    use, before anything is trained or written."""
    from pathlib import Path

    from shepherd.config import SEED_MAX, ConfigError
    from shepherd.experiment.hydra_setup import unwritable_reason
    from shepherd.policy_io import refuse_shipped

    out = Path(args.out)
    refuse_shipped(out, args.overwrite_shipped)
    refuse_shipped(out.with_suffix(".json"), args.overwrite_shipped)
    reason = unwritable_reason(out.parent)
    if reason is not None:
        raise ConfigError(f"--out={args.out!r} cannot be written ({reason}): allowed a path in a writable directory")
    for name in ("steps", "episodes", "samples"):
        if getattr(args, name) < 1:
            raise ConfigError(f"--{name}={getattr(args, name)!r} is out of range: allowed an integer >= 1")
    if not 0 <= args.seed <= SEED_MAX:
        raise ConfigError(f"--seed={args.seed!r} is out of range: allowed an integer in [0, {SEED_MAX}]")
    if args.goal_radii and not all(math.isfinite(r) and r > 0 for r in args.goal_radii):
        raise ConfigError(f"--goal-radii={args.goal_radii} is out of range: allowed finite radii > 0 (m)")
    if not 0.0 < args.aim_fraction <= 1.0 or (args.aim_fraction != 1.0 and not args.goal_radii):
        raise ConfigError(f"--aim-fraction={args.aim_fraction} is out of range: allowed (0, 1], "
                          f"and only with --goal-radii")


def main(argv: list[str] | None = None) -> None:
    from shepherd.experiment.hydra_setup import one_line_errors

    args = parser().parse_args(argv)
    with one_line_errors(f"--out={args.out!r}"):
        check_arguments(args)
        m = make_herd_driver(args.out, steps=args.steps, seed=args.seed, episodes=args.episodes,
                             overwrite_shipped=args.overwrite_shipped, goal_radii=args.goal_radii,
                             samples=args.samples, aim_fraction=args.aim_fraction)
    v = m["validation_p2p_selection_n2_m5"]
    print(f"wrote {args.out}: distill MSE {m['distill_mse_m2_s2']:.3f} (m/s)^2; P2P selection over it: "
          f"{100 * v['success_rate']:.1f}% success, t* median {v['settling_time']['median']:.2f} s")


if __name__ == "__main__":
    main()
