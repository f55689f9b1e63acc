"""Defaults have one home each: the config schemas are derived from the physics dataclasses, an
algorithm's fast preset (``algo=<name>``) is its config dataclass's defaults, and the paper presets
in conf/algo only set fields of the algorithm they extend."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from shepherd.algorithms import ALGORITHMS, Learner
from shepherd.config import LevelConfig, PhysicsConfig, TargetsConfig
from shepherd.physics import PhysicsParams, ScenarioParams
from shepherd.physics.dynamics import Cohesion

CONF = Path(__file__).resolve().parents[1] / "conf"
PRESETS = sorted(p.stem for p in (CONF / "algo").glob("*.yaml"))  # <algo>_paper, <algo>_scratch, mappo_set


def test_physics_config_defaults_match_physics_params() -> None:
    params = dataclasses.asdict(PhysicsParams())
    assert params.pop("cohesion") is None  # the paper's Langevin targets; the flock term is env.targets'
    assert dataclasses.asdict(PhysicsConfig()) == params


def test_targets_config_defaults_match_cohesion_and_scenario() -> None:
    targets = dataclasses.asdict(TargetsConfig())
    assert targets.pop("model") == "langevin" and targets.pop("group_radius") == ScenarioParams().group_radius
    assert targets == dataclasses.asdict(Cohesion())


def test_level_config_defaults_match_scenario_params() -> None:
    level, scenario = LevelConfig(), ScenarioParams()
    for key in ("n_herders", "n_targets", "horizon", "containment_time", "chi_star"):
        assert getattr(level, key) == getattr(scenario, key), key


def test_algorithm_registry_is_flat() -> None:
    assert set(ALGORITHMS) == {"ppo", "dqn", "apg", "mappo", "dqn_ps"}
    for name, cls in ALGORITHMS.items():
        assert issubclass(cls, Learner) and cls.name == name
        assert cls.family == ("selection" if name in ("mappo", "dqn_ps") else "driving"), name
        assert cls.config_class().name == name


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_composed_fast_preset_is_the_dataclass_defaults(name: str, compose) -> None:
    composed = OmegaConf.to_container(compose("train", [f"algo={name}"]).algo, resolve=True)
    assert composed == dataclasses.asdict(ALGORITHMS[name].config_class())


@pytest.mark.parametrize("preset", PRESETS)
def test_presets_only_set_fields_of_their_algorithm(preset: str, compose) -> None:
    raw = OmegaConf.to_container(OmegaConf.load(CONF / "algo" / f"{preset}.yaml"))
    base = raw.pop("defaults")[0]
    # <algo>_paper, <algo>_scratch, <algo>_<what>_scratch (ppo_herd_scratch), or a variant of the
    # fast preset that keeps preset=fast (mappo_set: the set selector's training keys)
    kind = preset.rsplit("_", 1)[-1]
    kind = kind if kind in ("paper", "scratch") else "fast"
    assert preset.startswith(f"{base}_"), "a preset extends the algorithm it is named after"
    fields = {f.name for f in dataclasses.fields(ALGORITHMS[base].config_class)}
    assert set(raw) <= fields, f"unknown keys in conf/algo/{preset}.yaml: {set(raw) - fields}"
    level = "selection" if ALGORITHMS[base].family == "selection" else "driving"
    composed = compose("train", [f"level={level}", f"algo={preset}"]).algo
    assert composed.name == base and composed.preset == kind
    for key, value in raw.items():
        assert composed[key] == (pytest.approx(value) if isinstance(value, float) else value), key


def test_epsilon_decay_is_read_per_episode_at_both_levels(compose) -> None:
    """Table A2's "exploration rate decay 1e-3 (5e-5)" as one reading: a linear decrease per
    episode, 1 -> 0.05 over 0.95 / decay episodes, of 600 env steps (driving: 60 s at dt 0.05,
    about half of them run to the horizon early on) or 600 decisions (selection: 150 s / 0.25 s)."""
    for preset, decay, per_episode in (("dqn_paper", 1e-3, 600), ("dqn_ps_paper", 5e-5, 600)):
        algo = compose("train", [f"algo={preset}", f"level={'driving' if preset == 'dqn_paper' else 'selection'}"]).algo
        assert algo.eps_init == 1.0 and algo.eps_end == 0.05, preset
        episodes = (algo.eps_init - algo.eps_end) / decay
        assert algo.eps_anneal_frames == pytest.approx(episodes * per_episode, rel=0.01), preset


def test_dqn_ps_paper_reads_unscaled_positions(compose) -> None:
    """The paper's selection DQN takes the raw positions (m); the fast preset's features are built
    on positions / rho_0."""
    from shepherd.experiment.builders import build_training

    tiny = ["level=selection", "algo.num_envs=2", "algo.total_frames=8"]
    paper = build_training(compose("train", [*tiny, "algo=dqn_ps_paper"])).learner
    fast = build_training(compose("train", [*tiny, "algo=dqn_ps"])).learner
    assert paper.q_net.scale == 1.0 and paper.q_net.features.mode == "raw"
    assert fast.q_net.scale == 25.0


def test_mappo_paper_critic_reads_the_papers_global_state(compose) -> None:
    """The paper's MAPPO critic reads the 14 numbers [H_1, H_2, T_1..T_5]; the 28-input critic over
    both herders' observations stays the fast preset's. One value for the team, whatever the row order."""
    import torch

    from shepherd.experiment.builders import build_training

    tiny = ["level=selection", "algo.num_envs=2", "algo.total_frames=8"]
    paper = build_training(compose("train", [*tiny, "algo=mappo_paper"])).learner.critic_net
    fast = build_training(compose("train", [*tiny, "algo=mappo"])).learner.critic_net
    assert paper.inputs == "global" and fast.inputs == "observations"
    assert paper.net[0].in_features == 14
    assert sum(p.numel() for p in fast.parameters() if p.dim() == 2 and p.shape[-1] == 28) > 0
    obs = torch.randn(3, 2, 14) * 10
    value = paper(obs)
    assert value.shape == (3, 2, 1) and torch.equal(value[:, 0], value[:, 1])
    changed = obs.clone()
    changed[:, 1] += 1.0  # herder 2's row is the same state seen from herder 2: not read
    assert torch.equal(paper(changed), value)
