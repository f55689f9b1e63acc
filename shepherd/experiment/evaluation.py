"""The paper's validation protocol: many seeded episodes, all batched, metrics per episode.

Episode ``e`` of seed ``s`` starts from positions that depend only on ``(s, e)``
(:func:`shepherd.physics.episode_initial_conditions`), and, with a perturbed scenario
(``env=robust``), draws its sigma, zeta and beta from ``(s, e)`` too
(:func:`shepherd.physics.episode_physics`), so every controller sees the same episodes. The
target noise comes from the env's generator, seeded with ``s`` and the batch
index: the same ``(seed, episodes, batch_size)`` gives the same numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch
from tensordict import TensorDictBase
from tqdm.auto import tqdm

from shepherd.envs.shepherd_env import ShepherdEnv
from shepherd.metrics import (cooperation_series, episode_metrics, scaling_metrics, summarize, summarize_scaling,
                              summarize_tracking, tracking_metrics)
from shepherd.physics.dynamics import PERTURBABLE, EnvPhysics
from shepherd.physics.initial import episode_initial_conditions
from shepherd.physics.perturbation import episode_physics
from shepherd.physics.simulator import ScenarioParams
from shepherd.tasks import HerdingTask, Task

Policy = Callable[[TensorDictBase], TensorDictBase]


@dataclass
class EvaluationResult:
    """Per-episode metrics (``[E]`` tensors), their summary and optional trajectories."""

    name: str
    per_episode: dict[str, torch.Tensor]
    summary: dict[str, object]
    wall_time_s: float
    example: dict[str, np.ndarray] = field(default_factory=dict)  # episode 0: positions over time
    trajectories: dict[str, np.ndarray] | None = None
    episode_info: dict[str, torch.Tensor] = field(default_factory=dict)  # per-episode conditions, e.g. drawn sigma


def evaluate_controller(controller: Policy, scenario: ScenarioParams, episodes: int = 1000, seed: int = 0, *,
                        batch_size: int | None = None, goal=None, device: str = "cpu", compile_physics: bool = False,
                        save_trajectories: bool = False, progress: bool = True, name: str = "controller",
                        task: Callable[[ScenarioParams], Task] = HerdingTask, tracking: bool = False,
                        scaling: bool = False) -> EvaluationResult:
    """Run ``episodes`` seeded episodes of ``controller`` and compute the paper's metrics.

    Each batch runs until every episode in it has terminated or reached the horizon; an
    episode's records stop at its own end. ``controller`` maps the env TensorDict to one holding
    ``("herders", "action")`` and optionally ``("herders", "selected")``; if it has a ``reset``
    method it is called at the start of each batch. ``task`` builds the task the env runs (the
    level's evaluation task; controllers act with velocities). ``tracking``: also compute the
    tracking metrics (:func:`shepherd.metrics.tracking_metrics`) for a moving goal; ``scaling``:
    the large-herd ones (:func:`shepherd.metrics.scaling_metrics`).
    """
    if episodes < 1:
        raise ValueError(f"episodes={episodes} is out of range: allowed >= 1")
    batch_size = episodes if batch_size is None else min(int(batch_size), episodes)
    if batch_size < 1:
        raise ValueError(f"batch_size={batch_size} is out of range: allowed >= 1")
    t_start = time.perf_counter()
    chunks, example, trajectories, infos = [], {}, [], []
    n_batches = (episodes + batch_size - 1) // batch_size
    for i in range(n_batches):
        ids = torch.arange(i * batch_size, min((i + 1) * batch_size, episodes))
        env = ShepherdEnv(scenario, len(ids), goal=goal, device=device, seed=seed * 7919 + i,
                          compile_physics=compile_physics, task=task(scenario))
        keep = "all" if save_trajectories else ("first" if i == 0 else None)
        physics = None
        if scenario.perturbation.active:
            physics, floored = episode_physics(seed, ids, scenario.physics, scenario.perturbation)
            infos.append({**physics._asdict(), **{f"{k}_floored": floored[:, j] for j, k in enumerate(PERTURBABLE)}})
        rec = _rollout(env, controller, ids, seed, keep, progress, desc=f"{name} [{i + 1}/{n_batches}]",
                       physics=physics, record_series=tracking or scaling)
        chunks.append(episode_metrics(rec["inside"], rec["lengths"], scenario.physics.dt,
                                      scenario.containment_steps, scenario.horizon_steps,
                                      rec["increments"], rec["cooperation"]))
        if tracking:
            chunks[-1].update(tracking_metrics(rec["chi"], rec["centroid"], rec["lengths"], scenario.chi_star,
                                               scenario.goal_radius))
        if scaling:
            chunks[-1].update(scaling_metrics(rec["chi"], rec["mean_distance"], rec["lengths"], scenario.physics.dt,
                                              scenario.goal_radius))
            if i == 0:
                example_series = {k: rec[k][0, : int(rec["lengths"][0]) + 1].cpu().numpy()
                                  for k in ("chi", "mean_distance", "std_distance")}
        if i == 0:
            n0 = int(rec["lengths"][0]) + 1
            example = {k: rec[k][0, :n0].cpu().numpy() for k in ("herders", "targets", "centers")}
            example["selected"] = rec["selected"][0, : n0 - 1].cpu().numpy()
            example["dt"] = np.asarray(scenario.physics.dt)
        if save_trajectories:
            trajectories.append({k: rec[k].cpu().numpy() for k in ("herders", "targets", "centers", "selected", "lengths")})
    per_episode = {k: torch.cat([c[k] for c in chunks]) for k in chunks[0]}
    wall = time.perf_counter() - t_start
    summary = summarize(per_episode)
    summary["wall_time_s"] = wall
    if tracking:
        summary["tracking"] = summarize_tracking(per_episode)
    if scaling:
        summary["scaling"] = summarize_scaling(per_episode)
        example.update(example_series)
    info = {k: torch.cat([c[k] for c in infos]) for k in infos[0]} if infos else {}
    if info:
        p = scenario.perturbation
        summary["perturbation"] = {"scale": p.scale, "floor": p.floor, "params": list(p.params),
                                   "floored_draws": int(sum(int(info[f"{k}_floored"].sum()) for k in PERTURBABLE))}
    traj = _stack_trajectories(trajectories, scenario.physics.dt) if save_trajectories else None
    if traj is not None:
        traj.update({k: v.numpy() for k, v in info.items()})
    return EvaluationResult(name, per_episode, summary, wall, example, traj, info)


@torch.no_grad()
def _rollout(env: ShepherdEnv, controller: Policy, ids: torch.Tensor, seed: int, keep_positions: str | None,
             progress: bool, desc: str, physics: EnvPhysics | None = None, record_series: bool = False
             ) -> dict[str, torch.Tensor]:
    """Run one batch to its end. ``keep_positions``: ``"all"`` environments' positions at every
    step, only the ``"first"`` one's (for the example plots), or None. ``record_series``: also record, at
    every state, chi, the targets' centroid distance from the goal centre and the mean and std of
    the targets' distances from it (m)."""
    s = env.scenario
    b, n, k_max = len(ids), s.n_herders, s.horizon_steps
    herders0, targets0 = episode_initial_conditions(seed, ids, s.n_herders, s.n_targets, s.start_radius)
    init = {"init_herder_pos": herders0.to(env.device), "init_target_pos": targets0.to(env.device)}
    if physics is not None:
        init.update({f"init_{k}": v.to(env.device) for k, v in physics._asdict().items()})
    reset_td = env.reset(env.full_done_spec.zero().update(init))
    if hasattr(controller, "reset"):
        controller.reset(None)
    dev = env.device
    inside = torch.zeros(b, k_max + 1, dtype=torch.bool, device=dev)
    increments = torch.zeros(b, k_max, device=dev)
    cooperation = torch.zeros(b, k_max, device=dev)
    selected_all = torch.full((b, k_max, n), -1, dtype=torch.long, device=dev)
    lengths = torch.full((b,), k_max, dtype=torch.long, device=dev)
    done = torch.zeros(b, dtype=torch.bool, device=dev)
    pos = {"herders": [], "targets": [], "centers": []}
    td = reset_td
    inside[:, 0] = td["chi"].squeeze(-1) >= s.chi_star
    series = {k: torch.zeros(b, k_max + 1, device=dev) for k in SERIES} if record_series else None
    if series:
        _record_series(series, td, 0)
    rows = slice(None) if keep_positions == "all" else slice(0, 1)
    if keep_positions:
        _append_positions(pos, td, rows)
    bar = tqdm(total=k_max, desc=desc, disable=not progress, unit="step", leave=False, mininterval=0.5)
    k = 0
    for k in range(k_max):
        td = controller(td)
        selected = td.get(("herders", "selected"), None)
        if selected is not None:
            selected_all[:, k] = selected
        h_before = td["herder_pos"]
        nxt = env.step(td)["next"]
        increments[:, k] = (nxt["herder_pos"] - h_before).norm(dim=-1).mean(dim=-1)
        inside[:, k + 1] = nxt["chi"].squeeze(-1) >= s.chi_star
        if series:
            _record_series(series, nxt, k + 1)
        ended = nxt["done"].squeeze(-1)
        lengths = torch.where(ended & ~done, torch.full_like(lengths, k + 1), lengths)
        done = done | ended
        if keep_positions:
            _append_positions(pos, nxt, rows)
        td = nxt
        if (k + 1) % 50 == 0:  # syncing on done.all() every step would cost more than the check saves
            bar.update(50)
            bar.set_postfix(running=int((~done).sum()), refresh=False)
            if bool(done.all()):
                break
    bar.close()
    steps = k + 1
    cooperation[:, :steps] = cooperation_series(selected_all[:, :steps]) if n > 1 else float("nan")
    rec = {"inside": inside[:, : steps + 1], "increments": increments[:, :steps], "lengths": lengths,
           "cooperation": cooperation[:, :steps], "selected": selected_all[:, :steps]}
    if keep_positions:
        rec.update({key: torch.stack(v, dim=1) for key, v in pos.items()})
    if series:
        rec.update({key: v[:, : steps + 1] for key, v in series.items()})
    return rec


SERIES = ("chi", "centroid", "mean_distance", "std_distance")


def _record_series(series: dict[str, torch.Tensor], td: TensorDictBase, k: int) -> None:
    center = td["goal_center"]
    dist = (td["target_pos"] - center.unsqueeze(-2)).norm(dim=-1)
    series["chi"][:, k] = td["chi"].squeeze(-1)
    series["centroid"][:, k] = (td["target_pos"].mean(dim=-2) - center).norm(dim=-1)
    series["mean_distance"][:, k] = dist.mean(dim=-1)
    series["std_distance"][:, k] = dist.std(dim=-1)


def _append_positions(pos: dict[str, list], td: TensorDictBase, rows: slice) -> None:
    pos["herders"].append(td["herder_pos"][rows])
    pos["targets"].append(td["target_pos"][rows])
    pos["centers"].append(td["goal_center"][rows])


def _stack_trajectories(parts: list[dict[str, np.ndarray]], dt: float) -> dict[str, np.ndarray]:
    """Pad batches to one length and concatenate: ``herders [E, K+1, N, 2]`` etc."""
    k1 = max(p["herders"].shape[1] for p in parts)

    def pad(a: np.ndarray, length: int, fill) -> np.ndarray:
        widths = [(0, 0), (0, length - a.shape[1])] + [(0, 0)] * (a.ndim - 2)
        return np.pad(a, widths, mode="edge") if fill is None else np.pad(a, widths, constant_values=fill)

    out = {
        "herders": np.concatenate([pad(p["herders"], k1, None) for p in parts]),
        "targets": np.concatenate([pad(p["targets"], k1, None) for p in parts]),
        "goal_center": np.concatenate([pad(p["centers"], k1, None) for p in parts]),
        "selected": np.concatenate([pad(p["selected"], k1 - 1, -1) for p in parts]),
        "lengths": np.concatenate([p["lengths"] for p in parts]),
        "dt": np.asarray(dt),
    }
    return out
