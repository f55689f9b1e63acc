"""The paper's validation protocol: many seeded episodes, all batched, metrics per episode.

Episode ``e`` of seed ``s`` starts from positions that depend only on ``(s, e)``
(:func:`shepherd.physics.episode_initial_conditions`), and, with a perturbed scenario
(``env=robust``), draws its sigma, zeta and beta from ``(s, e)`` too
(:func:`shepherd.physics.episode_physics`), so every controller sees the same episodes. Their
target noise is counter-based, a function of ``(s, e, step)`` only
(:func:`shepherd.physics.noise.counter_normal`): the per-episode results do not depend on the
batch size or the device, to float tolerance.

Episodes run on the simulator and the level's task directly, without TorchRL (the env's
TensorDict bookkeeping cost more than the physics), and a batch drops its finished episodes as
it goes, so the longest episode does not step the whole batch.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np
import torch
from torch import Tensor
from tqdm.auto import tqdm

from shepherd.controllers.base import Controller
from shepherd.experiment.allocator import keep_freed_memory
from shepherd.experiment.background import child_signals
from shepherd.metrics import (DIAGNOSTIC_NAMES, cooperation_series, episode_metrics, jump_threshold,
                              scaling_metrics, summarize, summarize_scaling, summarize_tracking, tracking_metrics)
from shepherd.physics.dynamics import PERTURBABLE, EnvPhysics
from shepherd.physics.goal import inside_goal
from shepherd.physics.initial import episode_initial_conditions
from shepherd.physics.noise import episode_keys
from shepherd.physics.perturbation import episode_physics
from shepherd.physics.simulator import ScenarioParams, ShepherdSim
from shepherd.physics.vectors import mean_last, scalar
from shepherd.tasks import HerdingTask, Task
from shepherd.tasks.rewards import same_target_pairs

if TYPE_CHECKING:  # a TensorDict only for a plain callable (_as_tensordict); controllers read a dict
    from tensordict import TensorDictBase

Policy = Callable[["TensorDictBase"], "TensorDictBase"]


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
    # large herds: chi of every episode once a second, [E, K], held at its last value after the episode's end
    chi_per_second: np.ndarray | None = None


def evaluate_controller(controller: Policy, scenario: ScenarioParams, episodes: int = 1000, seed: int = 0, *,
                        batch_size: int | None = None, goal=None, device: str = "cpu", compile_physics: bool = False,
                        save_trajectories: bool = False, progress: bool = True, name: str = "controller",
                        task: Callable[[ScenarioParams], Task] = HerdingTask, tracking: bool = False,
                        scaling: bool = False, workers: int = 1, diagnostics: bool = False,
                        while_waiting: Callable[[], None] | None = None) -> EvaluationResult:
    """Run ``episodes`` seeded episodes of ``controller`` and compute the paper's metrics.

    Each batch runs until every episode in it has terminated or reached the horizon; an
    episode's records stop at its own end. ``controller`` maps the env TensorDict to one holding
    ``("herders", "action")`` and optionally ``("herders", "selected")``; if it has a ``reset``
    method it is called at the start of each batch. ``task`` builds the task the env runs (the
    level's evaluation task; controllers act with velocities). ``tracking``: also compute the
    tracking metrics (:func:`shepherd.metrics.tracking_metrics`) for a moving goal; ``scaling``:
    the large-herd ones (:func:`shepherd.metrics.scaling_metrics`). ``diagnostics``: also count, per
    episode, the jumps by what the herder had within r_c before the step (another herder, and of
    those one that pursued the same target; else a target; else neither) and the targets' exits
    from the goal disk (:data:`DIAGNOSTIC_NAMES`).

    ``workers`` > 1 (CPU only): the batches run in that many forked processes of one thread each
    (with ``batch_size=None`` the episodes are split into ``workers`` contiguous batches). An
    episode's results do not depend on the batch it runs in, so they are the same for every
    ``workers`` and ``batch_size``; the gain is that the batches' tails, where a few episodes
    step alone and the per-step cost is all dispatch overhead, run side by side. ``while_waiting``
    (optional) is called once in this process while the workers compute (``evaluate.py`` imports
    its plotting there), or first thing without workers.
    """
    if episodes < 1:
        raise ValueError(f"episodes={episodes} is out of range: allowed >= 1")
    workers = int(workers)
    if workers < 1:
        raise ValueError(f"workers={workers} is out of range: allowed >= 1")
    if batch_size is None:
        batch_size = -(-episodes // workers)
    batch_size = min(int(batch_size), episodes)
    if batch_size < 1:
        raise ValueError(f"batch_size={batch_size} is out of range: allowed >= 1")
    keep_freed_memory()  # large per-step tensors reuse their pages (allocator.py): faster, the same bits
    t_start = time.perf_counter()
    n_batches = (episodes + batch_size - 1) // batch_size
    job = _BatchJob(controller, scenario, episodes, seed, batch_size, n_batches, goal, device, compile_physics,
                    save_trajectories, progress, name, task, tracking, scaling, diagnostics=diagnostics)
    workers = min(workers, n_batches)
    if workers > 1 and torch.device(device).type == "cpu" and _can_fork():
        parts = _run_forked(job, workers, while_waiting)
    else:
        if while_waiting is not None:
            while_waiting()
        parts = [job(i) for i in range(n_batches)]
    chunks = [part["metrics"] for part in parts]
    infos = [part["info"] for part in parts if part["info"]]
    example = parts[0]["example"]
    per_episode = {k: torch.cat([c[k] for c in chunks]) for k in chunks[0]}
    wall = time.perf_counter() - t_start
    summary = summarize(per_episode)
    summary["wall_time_s"] = wall
    if tracking:
        summary["tracking"] = summarize_tracking(per_episode)
    if scaling:
        summary["scaling"] = summarize_scaling(per_episode)
    info = {k: torch.cat([c[k] for c in infos]) for k in infos[0]} if infos else {}
    if info:
        p = scenario.perturbation
        summary["perturbation"] = {"scale": p.scale, "floor": p.floor, "params": list(p.params),
                                   "floored_draws": int(sum(int(info[f"{k}_floored"].sum()) for k in PERTURBABLE))}
    traj = _stack_trajectories([part["trajectories"] for part in parts], scenario.physics.dt) \
        if save_trajectories else None
    if traj is not None:
        traj.update({k: v.numpy() for k, v in info.items()})
    chi_s = np.concatenate([part["chi_per_second"] for part in parts]) if scaling else None
    return EvaluationResult(name, per_episode, summary, wall, example, traj, info, chi_s)


def chi_per_second(chi_t: torch.Tensor, lengths: torch.Tensor, dt: float, horizon_steps: int) -> np.ndarray:
    """``chi_t [B, K+1]`` (one value per state) at t = 0, 1, 2... s up to the horizon
    (``horizon_steps``), ``[B, horizon_steps/steps + 1]`` float32, whatever K the batch reached;
    past an episode's last state (``lengths [B]``, in steps, <= K) its last chi is held, as
    :func:`shepherd.metrics.scaling_metrics` counts an episode that ended early."""
    steps = max(1, int(round(1.0 / dt)))
    idx = torch.arange(0, int(horizon_steps) + 1, steps, device=chi_t.device)
    at = torch.minimum(idx.unsqueeze(0), lengths.long().unsqueeze(-1))
    return chi_t.gather(1, at).float().cpu().numpy()


@dataclass
class _BatchJob:
    """Batch ``i`` of an evaluation, start to metrics: what :func:`evaluate_controller` runs in
    order, or hands to forked workers (:func:`_run_forked`)."""

    controller: Policy
    scenario: ScenarioParams
    episodes: int
    seed: int
    batch_size: int
    n_batches: int
    goal: object
    device: str
    compile_physics: bool
    save_trajectories: bool
    progress: bool
    name: str
    task: Callable[[ScenarioParams], Task]
    tracking: bool
    scaling: bool
    counter: object = None  # shared integers (forked workers): each batch's steps done, for the parent's bar
    diagnostics: bool = False

    @torch.inference_mode()  # no autograd bookkeeping: ~15% less per tensor op than no_grad on small batches
    def __call__(self, i: int) -> dict:
        scenario = self.scenario
        ids = torch.arange(i * self.batch_size, min((i + 1) * self.batch_size, self.episodes))
        keep = "all" if self.save_trajectories else ("first" if i == 0 else None)
        physics, info = None, {}
        if scenario.perturbation.active:
            physics, floored = episode_physics(self.seed, ids, scenario.physics, scenario.perturbation)
            info = {**physics._asdict(), **{f"{k}_floored": floored[:, j] for j, k in enumerate(PERTURBABLE)}}
        batch = _start_batch(self.controller, scenario, ids, self.seed, self.goal, self.device, self.compile_physics,
                             self.task, physics, self.diagnostics)
        on_sync = None if self.counter is None else (lambda steps: self.counter.__setitem__(i, steps))
        rec = _rollout(batch, keep, self.progress and self.counter is None,
                       desc=f"{self.name} [{i + 1}/{self.n_batches}]", record_series=self.tracking or self.scaling,
                       on_sync=on_sync)
        metrics = episode_metrics(rec["inside"], rec["lengths"], scenario.physics.dt, scenario.containment_steps,
                                  scenario.horizon_steps, rec["increments"], rec["cooperation"], rec["jumps"])
        if self.tracking:
            metrics.update(tracking_metrics(rec["chi"], rec["centroid"], rec["lengths"], scenario.chi_star,
                                            scenario.goal_radius))
        if self.diagnostics:
            metrics.update({name: v.double() for name, v in
                            zip(DIAGNOSTIC_NAMES, (*rec["contact_jumps"].unbind(-1), rec["target_exits"],
                                                   *rec["flings"].unbind(-1)))})
        if self.scaling:
            metrics.update(scaling_metrics(rec["chi"], rec["mean_distance"], rec["lengths"], scenario.physics.dt,
                                           scenario.goal_radius))
        example = {}
        if i == 0:
            n0 = int(rec["lengths"][0]) + 1
            example = {k: rec[k][0, :n0].cpu().numpy() for k in ("herders", "targets", "centers")}
            example["selected"] = rec["selected"][0, : n0 - 1].cpu().numpy()
            example["dt"] = np.asarray(scenario.physics.dt)
            if self.scaling:
                example.update({k: rec[k][0, :n0].cpu().numpy() for k in ("chi", "mean_distance", "std_distance")})
        chi_s = chi_per_second(rec["chi"], rec["lengths"], scenario.physics.dt, scenario.horizon_steps) \
            if self.scaling else None
        trajectories = None
        if self.save_trajectories:
            trajectories = {k: rec[k].cpu().numpy()
                            for k in ("herders", "targets", "centers", "selected", "lengths")}
        # plain tensors, not inference tensors, so that callers may use them freely
        metrics = {k: v.clone() for k, v in metrics.items()}
        info = {k: v.clone() for k, v in info.items()}
        return {"metrics": metrics, "info": info, "example": example, "trajectories": trajectories,
                "chi_per_second": chi_s}


def cpu_cores() -> int:
    """CPU cores this process may run on (its affinity mask, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _can_fork() -> bool:
    import multiprocessing as mp

    return "fork" in mp.get_all_start_methods()  # not on Windows: the batches then run in this process


_FORKED_JOB: _BatchJob | None = None  # what a forked worker runs (inherited, not pickled)


def _forked_batch(i: int) -> dict:
    torch.set_num_threads(1)  # one core per worker: the workers are the parallelism
    return _FORKED_JOB(i)


def _run_forked(job: _BatchJob, workers: int, while_waiting: Callable[[], None] | None = None) -> list[dict]:
    """Run ``job``'s batches in ``workers`` forked processes (results in batch order), with one
    progress bar in the parent over every batch's steps."""
    global _FORKED_JOB
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    job.counter = ctx.Array("q", job.n_batches, lock=False)  # one slot per batch: no two writers
    _FORKED_JOB = job
    total = job.n_batches * job.scenario.horizon_steps
    bar = tqdm(total=total, desc=f"{job.name} [{job.n_batches} batches, {workers} workers]", disable=not job.progress,
               unit="step", leave=False, mininterval=0.5)
    pool = ctx.Pool(workers, initializer=child_signals)
    done = False
    try:
        pending = pool.map_async(_forked_batch, range(job.n_batches), chunksize=1)
        if while_waiting is not None:
            while_waiting()
        while not pending.ready():
            pending.wait(0.5)
            bar.update(sum(job.counter) - bar.n)
        parts = pending.get()
        done = True
    finally:
        # finished: the workers leave on their own (close); otherwise they are killed (terminate)
        if done:
            pool.close()
        else:
            pool.terminate()
        pool.join()
        bar.close()
        _FORKED_JOB, job.counter = None, None
    return parts


MIN_BATCH = 16  # fewest environments stepped together (see _start_batch)


def _start_batch(controller: Policy, scenario: ScenarioParams, ids: Tensor, seed: int, goal, device: str,
                 compile_physics: bool, task: Callable[[ScenarioParams], Task], physics: EnvPhysics | None,
                 diagnostics: bool = False) -> "_Batch":
    """Episodes ``ids`` of ``seed`` at their start: positions, constants and noise keys from ``(seed, episode)``.

    A batch of fewer than :data:`MIN_BATCH` episodes is padded with copies of its last one (whose
    records are dropped): BLAS multiplies a handful of rows with other kernels than many, which
    round differently, and an episode's results must not depend on the batch it runs in.
    """
    pad = max(0, MIN_BATCH - len(ids))
    ids = torch.cat([ids, ids[-1:].expand(pad)])
    if physics is not None:
        physics = EnvPhysics(*(torch.cat([v, v[-1:].expand(pad)]).to(device) for v in physics))
    sim = ShepherdSim(scenario, len(ids), goal=goal, device=device, compile_physics=compile_physics)
    herders0, targets0 = episode_initial_conditions(seed, ids, scenario.n_herders, scenario.n_targets,
                                                    scenario.start_radius)
    sim.reset(None, herders=herders0.to(sim.device), targets=targets0.to(sim.device), physics=physics,
              noise_keys=episode_keys(seed, ids).to(sim.device))
    the_task = task(scenario).to(sim.device)
    the_task.reset(sim, torch.ones(len(ids), dtype=torch.bool, device=sim.device))
    if hasattr(controller, "reset"):
        controller.reset(None)
    return _Batch(sim, the_task, controller, episodes=len(ids) - pad, diagnostics=diagnostics)


class _Batch:
    """One batch of episodes stepped without TorchRL: the simulator, the task that observes it and
    the controller, advanced by :meth:`advance` (one physics step for every running episode).

    Finished episodes are dropped from the batch (:meth:`keep`), so the tail of long episodes
    does not step the whole batch; the controller reads the task's observations in a plain dict
    keyed as the env's TensorDict (``("herders", "observation")`` ...). Any other callable gets a
    TensorDict; without a ``keep`` method it must hold no per-environment state, because
    the batch shrinks under it.
    """

    def __init__(self, sim: ShepherdSim, task: Task, controller: Policy, episodes: int, diagnostics: bool = False):
        self.sim, self.task, self.controller = sim, task, controller
        self.episodes = episodes  # the first rows are the batch's episodes, any further ones padding
        self.jump_threshold = jump_threshold(sim.scenario.physics)
        self.direct = isinstance(controller, Controller) and type(controller).__call__ is Controller.__call__
        # diagnostics: after each advance, ``contact_jumps [B, 4]`` counts the step's jumps by what the
        # herder had within r_c before the step: another herder (and, of those, one that pursued the
        # same target); else a target; else neither. ``flings [B, 2]`` counts the targets kicked
        # (:func:`_flings`): with another target within r_c before the step, and without
        self.diagnostics = diagnostics
        self.contact_jumps: Tensor | None = None
        self.flings: Tensor | None = None

    def advance(self) -> tuple[Tensor, Tensor, Tensor]:
        """Step every environment once; returns ``(selected [B, N] or None, herder path increment
        [B] (m, mean over herders), jumps [B]``: herders whose step exceeded
        :func:`~shepherd.metrics.jump_threshold`)."""
        sim = self.sim
        center = sim.center
        h_rel = sim.herders - center.unsqueeze(-2)
        t_rel = sim.targets - center.unsqueeze(-2)
        obs = _Observations(self.task, sim)
        if self.direct:
            u, selected = self.controller.act(h_rel, t_rel, center, obs)
        else:  # any callable on the env's TensorDict
            td = self.controller(_as_tensordict(sim, obs))
            u, selected = td.get(("herders", "action")), td.get(("herders", "selected"), None)
        before, targets_before, velocities_before = sim.herders, sim.targets, sim.velocities
        r_c = sim.scenario.physics.r_c
        contacts = _contacts(before, targets_before, r_c, selected) if self.diagnostics else None
        self.task.advance(sim, u, selected)
        step = torch.linalg.vector_norm(sim.herders - before, dim=-1)  # [B, N] (m)
        jumped = step > scalar(self.jump_threshold, step)
        if contacts is not None:
            # the short-range term acts on the state before the step (explicit Euler), so a herder
            # that jumped had an agent within r_c then: "neither" stays 0 unless something else moves herders
            near_herder, same_target, near_target = contacts
            self.contact_jumps = torch.stack([jumped & near_herder, jumped & same_target,
                                              jumped & ~near_herder & near_target,
                                              jumped & ~near_herder & ~near_target], dim=-1).sum(dim=-2)
            self.flings = _flings(targets_before, velocities_before, sim.velocities, r_c,
                                  self.jump_threshold / sim.scenario.physics.dt)
        return selected, mean_last(step), jumped.sum(dim=-1)

    def keep(self, index: Tensor) -> None:
        self.sim.keep(index)
        self.task.keep(index)
        if hasattr(self.controller, "keep"):
            self.controller.keep(index)


def _contacts(herders: Tensor, targets: Tensor, r_c: float, selected: Tensor | None
              ) -> tuple[Tensor, Tensor, Tensor]:
    """``[B, N]`` bool each: the herder has another herder within ``r_c`` (m), as eq. (4) counts a
    pair (``|X_i - X_j| <= r_c``); one that also pursues the same target (``selected [B, N]``, the
    step's choices; all False without them); a target within ``r_c``."""
    hh = (herders.unsqueeze(-2) - herders.unsqueeze(-3)).square().sum(dim=-1)  # [B, N, N] (m^2)
    hh = hh + torch.diag(torch.full((herders.shape[-2],), float("inf"), device=herders.device))  # not itself
    close = hh <= r_c**2
    same = torch.zeros_like(close) if selected is None else same_target_pairs(selected)
    ht = (herders.unsqueeze(-2) - targets.unsqueeze(-3)).square().sum(dim=-1)  # [B, N, M] (m^2)
    return close.any(dim=-1), (close & same).any(dim=-1), (ht <= r_c**2).any(dim=-1)


def _flings(targets_before: Tensor, velocities_before: Tensor, velocities: Tensor, r_c: float,
            kick: float) -> Tensor:
    """``[B, 2]`` counts of the targets flung by one step: those that had another target within
    ``r_c`` (m) at the state before it (``targets_before [B, M, 2]``, m), and the rest.

    A target is flung when the step changed its velocity (``velocities_before`` to ``velocities``,
    ``[B, M, 2]``, m/s) by more than ``kick`` (m/s; the evaluator passes the herders' jump
    threshold over dt, a herder's top speed): a kick no bounded contact gives (one pair under
    ``force_cap`` changes it by at most ``force_cap * dt``, 10 m/s at the defaults), which an
    unbounded ``1 / r^2`` term gives at every close approach."""
    flung = torch.linalg.vector_norm(velocities - velocities_before, dim=-1) > kick  # [B, M]
    tt = (targets_before.unsqueeze(-2) - targets_before.unsqueeze(-3)).square().sum(dim=-1)  # [B, M, M] (m^2)
    tt = tt + torch.diag(torch.full((targets_before.shape[-2],), float("inf"), device=tt.device))  # not itself
    near_target = (tt <= r_c**2).any(dim=-1)
    return torch.stack([flung & near_target, flung & ~near_target], dim=-1).sum(dim=-2)


class _Observations:
    """The task's observations of the current state, keyed as the env's TensorDict
    (``("herders", "observation")`` ...), computed on first read: heuristics never read them.
    The env's raw-state keys (``target_vel`` ...) are there too, read from the simulator."""

    RAW = {"herder_pos": "herders", "target_pos": "targets", "target_vel": "velocities", "goal_center": "center"}

    def __init__(self, task: Task, sim: ShepherdSim):
        self.task, self.sim, self._values = task, sim, None

    def _all(self) -> dict:
        if self._values is None:
            self._values = {("herders", k): v for k, v in self.task.observations(self.sim).items()}
        return self._values

    def get(self, key, default=None):
        if key in self.RAW:  # the raw state: no observation is computed for it
            return getattr(self.sim, self.RAW[key])
        return self._all().get(key, default)

    def __getitem__(self, key):
        return self._all()[key]

    def items(self):
        return self._all().items()


def _as_tensordict(sim: ShepherdSim, obs: _Observations) -> TensorDictBase:
    """The raw-state keys of :class:`ShepherdEnv`'s TensorDict (for controllers that read it)."""
    from tensordict import TensorDict

    b, n = sim.batch_size, sim.scenario.n_herders
    herders = TensorDict({k[1]: v for k, v in obs.items()}, batch_size=(b, n))
    return TensorDict({"herders": herders, "herder_pos": sim.herders, "target_pos": sim.targets,
                       "target_vel": sim.velocities, "goal_center": sim.center, "time": sim.time.unsqueeze(-1),
                       "chi": sim.chi_now.unsqueeze(-1)}, batch_size=(b,))


@torch.no_grad()
def _rollout(batch: _Batch, keep_positions: str | None, progress: bool, desc: str, record_series: bool = False,
             sync_every: int = 20, on_sync: Callable[[int], None] | None = None) -> dict[str, torch.Tensor]:
    """Run one batch to its end. ``keep_positions``: ``"all"`` environments' positions at every
    step, only the ``"first"`` one's (for the example plots), or None. ``record_series``: also record, at
    every state, chi, the targets' centroid distance from the goal centre and the mean and std of
    the targets' distances from it (m).

    Every ``sync_every`` steps the batch drops the episodes that have ended (one host sync); an
    episode stepped past its end in between has its records cut at its own length, as the
    metrics read them. ``on_sync(steps)`` (optional) is told, at each sync and at the end, how
    many of the horizon's steps are done (all of them once every episode has ended).

    Between two syncs the batch's rows do not change, so each step's records are only collected
    (:class:`_Window`) and written into the per-episode arrays at the sync, a few tensor ops for
    the whole window instead of a dozen indexed writes per step (at small batches every op is
    dispatch overhead, and the long tail of a batch is small batches). The tensors a controller
    returns are held until the sync, so it must return new ones each step, not refill a buffer.
    """
    sim = batch.sim
    s = sim.scenario
    b, n, k_max = sim.batch_size, s.n_herders, s.horizon_steps
    dev = sim.device
    inside = torch.zeros(b, k_max + 1, dtype=torch.bool, device=dev)
    increments = torch.zeros(b, k_max, device=dev)
    jumps = torch.zeros(b, dtype=torch.long, device=dev)
    selected_all = torch.full((b, k_max, n), -1, dtype=torch.long, device=dev)
    lengths = torch.full((b,), k_max, dtype=torch.long, device=dev)
    done = torch.zeros(b, dtype=torch.bool, device=dev)
    rows = torch.arange(b, device=dev)  # batch row of each running environment
    chi_star = scalar(s.chi_star, sim.chi_now)
    inside[:, 0] = sim.chi_now >= chi_star
    series = {k: torch.zeros(b, k_max + 1, device=dev) for k in SERIES} if record_series else None
    diagnostics = batch.diagnostics
    if diagnostics:  # jumps by contact kind [B, 4], target flings by contact kind [B, 2], targets leaving the goal [B]
        contact_jumps = torch.zeros(b, 4, dtype=torch.long, device=dev)
        flings = torch.zeros(b, 2, dtype=torch.long, device=dev)
        exits = torch.zeros(b, dtype=torch.long, device=dev)
        was_inside = inside_goal(sim.targets, sim.center, s.goal_radius)
    if series:
        for key, value in zip(SERIES, _series_values(sim)):
            series[key][:, 0] = value
    # positions: "all" keeps every row's, "first" row 0's while episode 0 is in the batch (it is
    # the first row until it is dropped, as the kept rows stay in order); both are held at an
    # episode's last state afterwards (_held)
    first_present = keep_positions == "first"
    pos: dict[str, list[Tensor]] = {"herders": [], "targets": [], "centers": []}
    last = {"herders": sim.herders.clone(), "targets": sim.targets.clone(), "centers": sim.center.clone()}
    if keep_positions:
        _append_positions(pos, last, keep_positions)
    bar = tqdm(total=k_max, desc=desc, disable=not progress, unit="step", leave=False, mininterval=0.5)
    window = _Window()
    k = 0
    for k in range(k_max):
        selected, step_length, step_jumps = batch.advance()
        window.add(selected=selected, increment=step_length, inside=sim.chi_now >= chi_star, jumps=step_jumps,
                   ended=sim.ended)
        if series:
            window.add(**dict(zip(SERIES, _series_values(sim))))
        if diagnostics:
            now_inside = inside_goal(sim.targets, sim.center, s.goal_radius)
            window.add(contact_jumps=batch.contact_jumps, flings=batch.flings,
                       exits=(was_inside[rows] & ~now_inside).sum(dim=-1))
            was_inside[rows] = now_inside
        if keep_positions == "all":
            for key, value in (("herders", sim.herders), ("targets", sim.targets), ("centers", sim.center)):
                last[key][rows] = value
            _append_positions(pos, last, keep_positions)
        elif first_present:
            for key, value in (("herders", sim.herders), ("targets", sim.targets), ("centers", sim.center)):
                pos[key].append(value[:1].clone())
        sync = (k + 1) % sync_every == 0
        if sync or k + 1 == k_max:
            # the window's records, into the episodes' rows: an episode's first ended step sets its
            # length, and its steps from its length on keep no choice (-1) and count no jump
            w = window.take()
            width = w["ended"].shape[1]
            k0 = k + 1 - width
            if "selected" in w and w["selected"].shape[1] != width:
                raise ValueError(f"controller {batch.controller!r} returned selected on some steps and None on "
                                 f"others: allowed one or the other throughout")
            ended = w["ended"].any(dim=-1)
            newly = ended & ~done[rows]
            first_end = k0 + 1 + w["ended"].to(torch.int8).argmax(dim=-1)
            lengths[rows] = torch.where(newly, first_end, lengths[rows])
            done[rows] |= ended
            counted = torch.arange(k0, k + 1, device=dev) < lengths[rows].unsqueeze(-1)  # [B', w]
            if "selected" in w:
                selected_all[rows, k0: k + 1] = torch.where(counted.unsqueeze(-1), w["selected"], -1)
            increments[rows, k0: k + 1] = w["increment"]
            inside[rows, k0 + 1: k + 2] = w["inside"]
            jumps[rows] += torch.where(counted, w["jumps"], 0).sum(dim=-1)
            if series:
                for key in SERIES:
                    series[key][rows, k0 + 1: k + 2] = w[key]
            if diagnostics:
                contact_jumps[rows] += torch.where(counted.unsqueeze(-1), w["contact_jumps"], 0).sum(dim=-2)
                flings[rows] += torch.where(counted.unsqueeze(-1), w["flings"], 0).sum(dim=-2)
                exits[rows] += torch.where(counted, w["exits"], 0).sum(dim=-1)
        if sync:
            running = ~done[rows]
            count = int(running.sum())
            bar.update(sync_every)
            bar.set_postfix(running=count, refresh=False)
            if on_sync is not None:
                on_sync(k + 1 if count else k_max)
            if count == 0:
                break
            if count < rows.numel() and rows.numel() > MIN_BATCH:
                # keep the running ones, and enough ended ones to stay at MIN_BATCH (see _start_batch)
                order = torch.argsort((~running).to(torch.int8), stable=True)
                index = order[: max(count, MIN_BATCH)].sort().values
                batch.keep(index)
                rows = rows[index]
                first_present = first_present and int(index[0]) == 0
    bar.close()
    if on_sync is not None:
        on_sync(k_max)
    steps, e = k + 1, batch.episodes
    cooperation = cooperation_series(selected_all[:e, :steps]) if n > 1 else torch.full((e, steps), float("nan"))
    rec = {"inside": inside[:e, : steps + 1], "increments": increments[:e, :steps], "lengths": lengths[:e],
           "cooperation": cooperation, "selected": selected_all[:e, :steps], "jumps": jumps[:e]}
    if keep_positions:
        held = lengths[:e] if keep_positions == "all" else lengths[:1]
        rec.update({key: _held(torch.stack(v, dim=1)[:e], held, steps) for key, v in pos.items()})
    if diagnostics:
        rec.update({"contact_jumps": contact_jumps[:e], "flings": flings[:e], "target_exits": exits[:e]})
    if series:
        rec.update({key: v[:e, : steps + 1] for key, v in series.items()})
    return rec


class _Window:
    """One sync period's per-step records of the batch's running rows, by name: :meth:`take`
    stacks each along a new step dimension (``[B', w, ...]``) and starts the next period."""

    def __init__(self) -> None:
        self._steps: dict[str, list[Tensor]] = {}

    def add(self, **records: Tensor | None) -> None:
        for key, value in records.items():
            if value is not None:
                self._steps.setdefault(key, []).append(value)

    def take(self) -> dict[str, Tensor]:
        out = {key: torch.stack(values, dim=1) for key, values in self._steps.items()}
        self._steps = {}
        return out


def _held(positions: Tensor, lengths: Tensor, steps: int) -> Tensor:
    """``positions [E, L, ...]`` (states from the start, ``L >= lengths + 1``) at the ``steps + 1``
    states of the rollout, each episode's last state (at its ``lengths [E]``) held after its end."""
    at = torch.minimum(torch.arange(steps + 1, device=positions.device).unsqueeze(0), lengths.unsqueeze(-1))
    at = at.reshape(*at.shape, *([1] * (positions.dim() - 2))).expand(-1, -1, *positions.shape[2:])
    return positions.gather(1, at)


SERIES = ("chi", "centroid", "mean_distance", "std_distance")


def _series_values(sim: ShepherdSim) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """The state's ``record_series`` values ``[B]`` each, in :data:`SERIES` order: chi, the
    targets' centroid distance from the goal centre, and the mean and std of their distances from it (m)."""
    center = sim.center
    dist = (sim.targets - center.unsqueeze(-2)).norm(dim=-1)
    return (sim.chi_now, (sim.targets.mean(dim=-2) - center).norm(dim=-1), dist.mean(dim=-1), dist.std(dim=-1))


def _append_positions(pos: dict[str, list], last: dict[str, Tensor], keep: str) -> None:
    """Append a copy of every environment's positions (``keep="all"``) or the first one's (the
    holding of an ended episode's last state is :func:`_held`'s)."""
    rows = slice(None) if keep == "all" else slice(0, 1)
    for key, value in last.items():
        pos[key].append(value[rows].clone())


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
