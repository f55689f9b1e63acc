"""Every headline speed figure in one run, each also as a ratio to the raw compiled physics
measured in that same run (absolute numbers drift +-30% on shared machines; ratios in one run do not).

    python benchmarks/headline.py                      # about 2-3 minutes on 2 cores
    python benchmarks/headline.py --episodes 1000 --out outputs/headline.md

Rows:
- raw physics: ``dynamics_step`` at B=1024, compiled (the reference) and eager;
- simulator step with the generator's noise (training) and with counter-based noise (evaluation);
- the evaluator (``evaluate_controller``) for the shipped hierarchy and P2P over ``--episodes``
  seeded episodes, in one process and over one forked worker per core (``evaluate.py``'s
  default): env-steps/s counted over the episodes' own lengths;
- one evaluator step split into its parts at B=1000 and B=16: observation, selector, driver,
  physics (one ``Task.step``), and the rest (the evaluator's bookkeeping);
- PPO driving training frames/s (``train.py level=driving algo=ppo``, a short run).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

from shepherd.controllers import controller_config, make_controller
from shepherd.experiment.allocator import keep_freed_memory
from shepherd.physics import PhysicsParams, ScenarioParams
from shepherd.physics.dynamics import compiled_dynamics_step, dynamics_step
from shepherd.physics.noise import episode_keys
from shepherd.physics.simulator import ShepherdSim
from shepherd.tasks import HerdingTask, drive_selected

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # run from anywhere: the sibling benchmark's timer
from env_throughput import _rate  # noqa: E402


def per_call(fn, seconds: float = 1.0) -> float:
    """Median seconds per call of ``fn`` (env_throughput's timing loop, one "env" per call)."""
    return 1.0 / _rate(fn, 1, seconds)


def raw_physics(batch: int, compiled: bool) -> float:
    """env-steps/s of the bare dynamics (noise drawn outside, as the simulator does)."""
    p = PhysicsParams()
    g = torch.Generator().manual_seed(0)
    h, t = torch.randn(batch, 2, 2, generator=g) * 10, torch.randn(batch, 5, 2, generator=g) * 10
    v, u, xi = torch.zeros(batch, 5, 2), torch.zeros(batch, 2, 2), torch.randn(batch, 5, 2, generator=g)
    step = compiled_dynamics_step(dynamic=False) if compiled else dynamics_step
    return batch / per_call(lambda: step(h, t, v, u, xi, p))


def sim_step(batch: int, counter: bool) -> float:
    """env-steps/s of ``ShepherdSim.step`` (eager), with the generator's or the counter-based noise."""
    sim = ShepherdSim(ScenarioParams(), batch, seed=0)
    sim.reset(None, noise_keys=episode_keys(0, torch.arange(batch)) if counter else None)
    u = torch.zeros(batch, 2, 2)

    def step():
        sim.step(u)
        if int(sim.step_count[0]) > 10_000:  # stay far from the horizon
            sim.step_count.zero_()

    return batch / per_call(step)


def evaluator(name: str, episodes: int, workers: int = 1) -> tuple[float, float]:
    """``(env-steps/s, wall s)`` of the evaluation protocol for the registered controller ``name``,
    in this process (``workers=1``) or split over forked single-thread workers."""
    from shepherd.experiment.evaluation import evaluate_controller

    scenario = ScenarioParams()
    ctrl = make_controller(controller_config(name, "controller"), scenario, "controller")
    t0 = time.perf_counter()
    res = evaluate_controller(ctrl, scenario, episodes, 0, progress=False, name=name, workers=workers)
    wall = time.perf_counter() - t0
    steps = float(res.per_episode["length"].sum()) / scenario.physics.dt
    return steps / wall, wall


@torch.inference_mode()  # as the evaluator runs
def parts(batch: int) -> dict[str, float]:
    """Milliseconds per evaluator step of each part of the shipped hierarchy, at ``batch`` envs.

    The selector decides once every ``decision_steps`` steps (``controller.decision_interval``):
    its row is one call (with the observations it builds), and its share of a step is that over
    ``decision_steps``; "bookkeeping" is the whole step minus the per-step shares of the parts."""
    from shepherd.experiment import evaluation as ev

    scenario = ScenarioParams()
    ctrl = make_controller(controller_config("mappo", "controller"), scenario, "controller")
    b = ev._start_batch(ctrl, scenario, torch.arange(batch), 0, None, "cpu", False, HerdingTask, None)
    sim, task = b.sim, b.task
    for _ in range(50):  # away from the start
        b.advance()
    center = sim.center
    h, t = sim.herders - center.unsqueeze(-2), sim.targets - center.unsqueeze(-2)
    obs = ev._Observations(task, sim)
    choice = ctrl.choose(h, t, obs)
    v, rg = sim.velocities, ctrl.driver_goal_radius  # read by a velocity-aware (goal-aware) driver only
    u = drive_selected(ctrl.driver, h, t, choice, rg, v)
    every = ctrl.schedule.decision_steps
    selector = per_call(lambda: ctrl.choose(h, t, ev._Observations(task, sim)))
    out = {"driver": per_call(lambda: drive_selected(ctrl.driver, h, t, choice, rg, v))}
    state = [x.clone() for x in (sim.herders, sim.targets, sim.velocities, sim.step_count, sim.streak)]

    def physics():
        task.step(sim, u, choice)
        sim.herders, sim.targets, sim.velocities, sim.step_count, sim.streak = [x.clone() for x in state]

    out["physics"] = per_call(physics)
    # every step of the schedule's cycle, so that one in ``every`` runs the selector
    whole = per_call(lambda: [_one_step(ev, b, sim, state) for _ in range(every)]) / every
    share = selector / every
    return {k: 1e3 * v for k, v in {
        f"selector, one call (every {every} steps)": selector, f"selector, per step (1/{every} of a call)": share,
        **out, "bookkeeping": whole - share - sum(out.values()), "whole step": whole}.items()}


def _one_step(ev, batch, sim, state) -> None:
    batch.advance()
    sim.herders, sim.targets, sim.velocities, sim.step_count, sim.streak = [x.clone() for x in state]


def training_fps(frames: int) -> float:
    """Frames/s of a short ``train.py level=driving algo=ppo`` run (collection plus update), from its
    progress.csv."""
    import csv

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, str(ROOT / "train.py"), "level=driving", "algo=ppo", f"algo.total_frames={frames}",
               "progress=false", "validation.every_frames=100000000", "checkpoint_every_s=0",
               "validation.episodes=2", "validation.final_episodes=2", f"hydra.run.dir={tmp}/run"]
        subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
        with open(Path(tmp) / "run" / "progress.csv") as f:
            rows = list(csv.DictReader(f))
        return statistics.median(float(r["fps"]) for r in rows[1:] or rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=200, help="episodes per evaluator row (default 200)")
    ap.add_argument("--train-frames", type=int, default=262_144, help="frames of the PPO row (default 262144)")
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    ap.add_argument("--out", type=Path, default=None, help="also write the markdown table here")
    args = ap.parse_args()
    keep_freed_memory()  # as evaluate.py and train.py run: the reference physics under the same allocator
    if args.threads:
        torch.set_num_threads(args.threads)
    rows: list[tuple[str, float, str]] = []
    ref = raw_physics(1024, compiled=True)
    rows.append(("raw physics, compiled, B=1024 (reference)", ref, "env-steps/s"))
    rows.append(("raw physics, eager, B=1024", raw_physics(1024, compiled=False), "env-steps/s"))
    gen, ctr = sim_step(1024, counter=False), sim_step(1024, counter=True)
    rows.append(("ShepherdSim.step, generator noise (training), B=1024", gen, "env-steps/s"))
    rows.append(("ShepherdSim.step, counter noise (evaluation), B=1024", ctr, "env-steps/s"))
    from shepherd.experiment.evaluation import cpu_cores

    walls = {}
    for name in ("mappo", "p2p"):
        for workers in sorted({1, cpu_cores()}):
            rate, walls[name, workers] = evaluator(name, args.episodes, workers)
            rows.append((f"evaluator, {name}, {args.episodes} episodes, {workers} worker(s) "
                         f"({walls[name, workers]:.1f} s)", rate, "env-steps/s"))
    for workers in sorted({1, cpu_cores()}):  # the hierarchy's rollout against P2P's on the same episodes
        rows.append((f"rollout wall time, mappo / p2p, {workers} worker(s)",
                     walls["mappo", workers] / walls["p2p", workers], "ratio"))
    rows.append(("PPO driving training", training_fps(args.train_frames), "frames/s"))
    lines = [f"torch {torch.__version__}, {torch.get_num_threads()} threads, "
             f"{time.strftime('%Y-%m-%d %H:%M')}", "",
             "| figure | value | unit | ratio to compiled physics |", "|---|---|---|---|"]
    lines += [f"| {n} | {v:.2f} | | |" if u == "ratio" else f"| {n} | {v:,.0f} | {u} | {v / ref:.3f} |"
              for n, v, u in rows]
    lines += ["", f"counter noise / generator noise, simulator step: {ctr / gen:.3f}", "",
              "| part of one evaluator step (shipped hierarchy), ms | B=1000 | B=16 |", "|---|---|---|"]
    big, small = parts(1000), parts(16)
    lines += [f"| {k} | {big[k]:.3f} | {small[k]:.3f} |" for k in big]
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
        args.out.with_suffix(".json").write_text(json.dumps({"rows": rows, "parts_1000": big, "parts_16": small}))


if __name__ == "__main__":
    main()
