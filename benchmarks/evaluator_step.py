"""Milliseconds per evaluator step (one physics step of every episode in a batch, with the
controller's decision and observations), and torch.profiler's table of where they go.

    python benchmarks/evaluator_step.py level=scaling env.compile=true                  # topological MAPPO, B = 100
    python benchmarks/evaluator_step.py --batch 100 level=scaling env.compile=true controller=p2p
    python benchmarks/evaluator_step.py --steps 200 level=scaling_10x100 env.compile=true
    python benchmarks/evaluator_step.py --diagnostics --no-profile level=scaling_10x100 env.compile=true

Arguments after the options are ``evaluate.py`` overrides; the first controller they name is
measured on episodes 0..B-1 of seed 0, as one batch of a forked ``evaluate.py`` worker runs them
(200 episodes over the default two workers: B = 100). One thread, like each worker. The first 50
steps (compilation, warm-up) are not timed; the profile covers 100 further steps.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from shepherd.config import build_goal, build_scenario
from shepherd.controllers import make_controller
from shepherd.envs.levels import get_level
from shepherd.experiment.evaluate_job import controller_configs
from shepherd.experiment.evaluation import _start_batch
from shepherd.experiment.hydra_setup import register_configs

CONF = Path(__file__).resolve().parent.parent / "conf"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=100, help="episodes stepped together (B)")
    ap.add_argument("--steps", type=int, default=300, help="timed steps")
    ap.add_argument("--no-profile", action="store_true", help="skip the torch.profiler table")
    ap.add_argument("--diagnostics", action="store_true",
                    help="also count jumps by contact kind and target exits (evaluate.py diagnostics=true)")
    args, overrides = ap.parse_known_args()
    torch.set_num_threads(1)
    register_configs()
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        cfg = compose("evaluate", overrides=overrides)
    scenario = build_scenario(cfg.level, cfg.env)
    name, (key, values) = next(iter(controller_configs(cfg).items()))
    controller = make_controller(values, scenario, key)
    batch = _start_batch(controller, scenario, torch.arange(args.batch), 0, build_goal(cfg.env), "cpu",
                         bool(cfg.env.compile), get_level(cfg.level.name).eval_task, None, args.diagnostics)
    with torch.no_grad():
        for _ in range(50):
            batch.advance()
        t0 = time.perf_counter()
        for _ in range(args.steps):
            batch.advance()
        ms = 1000 * (time.perf_counter() - t0) / args.steps
        print(f"{name} at N={scenario.n_herders}, M={scenario.n_targets}: {ms:.2f} ms per step at B={args.batch}")
        if not args.no_profile:
            from torch.profiler import ProfilerActivity, profile

            with profile(activities=[ProfilerActivity.CPU]) as prof:
                for _ in range(100):
                    batch.advance()
            print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=20))


if __name__ == "__main__":
    main()
