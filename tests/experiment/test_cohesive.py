"""``env.targets.model=cohesive`` through the configs and the evaluator: it composes with every level
and with ``env=robust``, the evaluation protocol starts cohesive groups and steps the flock term,
and out-of-range flock constants are one ``config error`` line (docs/errors.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from shepherd.config import build_scenario
from shepherd.controllers import make_controller
from shepherd.experiment.evaluation import evaluate_controller
from shepherd.physics.dynamics import Cohesion, PhysicsParams
from shepherd.physics.initial import episode_initial_conditions, gather_targets
from shepherd.physics.simulator import ScenarioParams

QUIET = ["hydra/job_logging=disabled", "hydra/hydra_logging=disabled", "hydra.output_subdir=null"]
EVAL = ["episodes=2", "video=false", "plots=false", "progress=false", "baseline=null", "controller=p2p"]
TRAIN = ["progress=false", "checkpoint_every_s=0", "validation.episodes=2", "validation.final_episodes=2",
         "validation.every_frames=1", "level.horizon=3", "eval_env.physics.dt=0.05", "algo.num_envs=8",
         "algo.rollout_steps=4", "algo.total_frames=32", "algo.minibatch_size=16"]


@pytest.mark.parametrize("extra", [["level=driving"], ["level=selection"], ["level=selection", "env=robust"],
                                   ["level=tracking"], ["level=scaling"]])
def test_cohesive_targets_compose_with_every_level(compose, extra: list[str]) -> None:
    cfg = compose("evaluate", [*extra, "env.targets.model=cohesive", "env.targets.attraction=50"])
    scenario = build_scenario(cfg.level, cfg.env)
    assert scenario.cohesive and scenario.physics.cohesion == Cohesion(attraction=50.0)
    assert scenario.group_radius == 2.0
    assert scenario.perturbation.active == ("env=robust" in extra)
    assert scenario.n_targets == cfg.level.n_targets
    plain = build_scenario(*(lambda c: (c.level, c.env))(compose("evaluate", extra)))
    assert not plain.cohesive and plain.physics.cohesion is None


def test_training_configs_carry_the_target_model(compose) -> None:
    cfg = compose("train", ["algo=ppo", "env.targets.model=cohesive", "eval_env.targets.model=cohesive"])
    assert build_scenario(cfg.level, cfg.env).cohesive
    assert build_scenario(cfg.level, cfg.eval_env, "eval_env").cohesive


def _radius(positions: torch.Tensor) -> torch.Tensor:
    """Largest distance of a target from the group's centre of mass, ``[..., M, 2] -> [...]``."""
    return (positions - positions.mean(dim=-2, keepdim=True)).norm(dim=-1).amax(dim=-1)


def test_evaluation_protocol_starts_groups_and_steps_the_flock_term() -> None:
    """The evaluator's episodes start from gathered groups (a function of (seed, episode)) and keep the
    flock term: with beta = 0 no herder moves the targets, and a cohesive group stays together while
    a Langevin one, from the same start, spreads."""
    radius = {}
    for name, cohesion in (("cohesive", Cohesion()), ("langevin", None)):
        scenario = ScenarioParams(horizon=8.0, physics=PhysicsParams(beta=0.0, cohesion=cohesion))  # a Langevin group is ~20 m wide by then
        res = evaluate_controller(make_controller("pierson_schwager", scenario), scenario, 16, seed=4,
                                  save_trajectories=True, progress=False)
        targets = torch.as_tensor(res.trajectories["targets"])  # [E, T, M, 2]
        if cohesion is not None:
            _, drawn = episode_initial_conditions(4, torch.arange(16), 2, 5, 25.0)
            torch.testing.assert_close(targets[:, 0], gather_targets(drawn, 25.0, 2.0))
            assert (_radius(targets[:, 0]) <= 2.0 + 1e-4).all()
        radius[name] = _radius(targets[:, -1])
    assert radius["cohesive"].median() < 2.0 and radius["langevin"].median() > 4.0, radius


# --------------------------------------------------------------------------- bad flock constants
CASES = {
    "model-unknown": ("evaluate.py", ["env.targets.model=flock"], ("env.targets.model", "'flock'", "langevin")),
    "attraction-below-repulsion": ("evaluate.py", ["env.targets.model=cohesive", "env.targets.attraction=5"],
                                   ("env.targets.attraction", "5", "> env.targets.repulsion = 10")),
    "attraction-inf": ("evaluate.py", ["env.targets.attraction=inf"], ("env.targets.attraction", "inf", "finite")),
    "repulsion-negative": ("evaluate.py", ["env.targets.repulsion=-1"], ("env.targets.repulsion", "-1", ">= 0")),
    "offset-zero": ("evaluate.py", ["env.targets.model=cohesive", "env.targets.offset=0"],
                    ("env.targets.offset", "0", "> 0")),
    "group-radius-zero": ("evaluate.py", ["env.targets.group_radius=0"], ("env.targets.group_radius", "0", "(0, ")),
    "group-radius-past-start": ("evaluate.py", ["env.targets.model=cohesive", "env.targets.group_radius=30"],
                                ("env.targets.group_radius", "30", "env.start_radius = 25")),
    "train-eval-env-offset": ("train.py", ["eval_env.targets.offset=-1"], ("eval_env.targets.offset", "-1", "> 0")),
}



@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_flock_constant_is_one_clear_line(name: str, cli, tmp_path: Path) -> None:
    script, args, needles = CASES[name]
    base = EVAL if script == "evaluate.py" else TRAIN
    code, stderr = cli(script, f"hydra.run.dir={tmp_path / 'run'}", *base, *args, *QUIET)
    assert "Traceback" not in stderr, stderr
    assert code == 2, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("config error: ") and "allowed" in lines[0], stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert not (tmp_path / "run" / "metrics.json").exists()
