"""The herd-driving env: each herder observes the target P2P chose for it, is scored on it plus
the team's selection reward, and a partial reset re-decides only the reset environments."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from shepherd.controllers import P2PController, p2p_targets
from shepherd.envs import HerdDrivingEnv
from shepherd.envs.levels import p2p_chooser
from shepherd.physics import ScenarioParams
from shepherd.tasks.commitment import RandomCommitChooser
from shepherd.tasks.rewards import RewardParams, driving_reward, selection_reward


def herd_driving_env(batch: int, seed: int, reward: RewardParams | None = None) -> HerdDrivingEnv:
    scenario = ScenarioParams()
    chooser, decision_steps = p2p_chooser(scenario)
    assert decision_steps == 30  # P2P's 0.3 s at the validation dt = 0.01 s
    return HerdDrivingEnv(scenario, batch, chooser, decision_steps=decision_steps, reward=reward, seed=seed)


def test_herd_driving_env_observes_the_p2p_target_and_scores_the_team() -> None:
    r = RewardParams(objective="driving", k_t=0.01)
    env = herd_driving_env(5, seed=1, reward=r)
    scenario = env.scenario
    check_env_specs(env)
    td = env.reset()
    center = td["goal_center"].unsqueeze(-2)
    h, t = td["herder_pos"] - center, td["target_pos"] - center
    sel = p2p_targets(P2PController(scenario), h, t)
    obs = td[("herders", "observation")]
    assert obs.shape == (5, 2, 4)
    torch.testing.assert_close(obs[..., :2], h)
    torch.testing.assert_close(obs[..., 2:], t.gather(1, sel.unsqueeze(-1).expand(5, 2, 2)))
    td[("herders", "action")] = torch.zeros(5, 2, 2)
    nxt = env.step(td)["next"]
    c = nxt["goal_center"]
    h1, t1 = nxt["herder_pos"], nxt["target_pos"]
    driven = t1.gather(1, sel.unsqueeze(-1).expand(5, 2, 2))
    expected = (driving_reward(h1, driven, torch.zeros(5, 2, 2), c, scenario.goal_radius, r)
                + selection_reward(t1, c, scenario.goal_radius, r).unsqueeze(-1))
    torch.testing.assert_close(nxt[("herders", "reward")].squeeze(-1), expected)


def test_herd_driving_partial_reset_keeps_the_other_envs_choices() -> None:
    env = herd_driving_env(3, seed=0)
    td = env.reset()
    td[("herders", "action")] = torch.zeros(3, 2, 2)
    td = env.step(td)["next"]
    schedule = env.task.schedule
    before, age = env.task.selected.clone(), schedule.age.clone()
    mask = torch.tensor([True, False, False])
    out = env.reset(td.update({"_reset": mask.unsqueeze(-1)}))
    assert torch.equal(env.task.selected[1:], before[1:]) and torch.equal(schedule.age[1:], age[1:])
    assert schedule.age[0] == 1
    chosen = out["target_pos"][0, env.task.selected[0]] - out["goal_center"][0]
    torch.testing.assert_close(out[("herders", "observation")][0, :, 2:], chosen)


def test_random_committed_chooser_holds_each_target_until_inside_and_resets_per_env() -> None:
    """algo.chooser=random (no heuristic): a herder keeps driving the target it drew while that
    target is outside rho_G, a partial reset frees only the reset env's herders, and the same seed
    gives the same draws."""
    scenario = ScenarioParams()
    env = HerdDrivingEnv(scenario, 4, RandomCommitChooser(scenario.goal_radius, seed=3), decision_steps=1, seed=0)
    td = env.reset()
    first = env.task.selected.clone()
    lock = env.task.chooser.commitment.lock
    outside = (td["target_pos"] - td["goal_center"].unsqueeze(-2)).norm(dim=-1).gather(1, first) > scenario.goal_radius
    assert outside.any()
    assert torch.equal(lock[outside], first[outside]) and (lock[~outside] == -1).all()
    for _ in range(20):  # 0.2 s: no target crosses from the 25 m start disk into the goal
        td[("herders", "action")] = torch.zeros(4, 2, 2)
        td = env.step(td)["next"]
    assert torch.equal(env.task.selected[outside], first[outside])
    chosen = td["target_pos"].gather(1, env.task.selected.unsqueeze(-1).expand(4, 2, 2)) - td["goal_center"].unsqueeze(-2)
    torch.testing.assert_close(td[("herders", "observation")][..., 2:], chosen)
    before = env.task.chooser.commitment.lock.clone()
    mask = torch.tensor([True, False, False, False])
    env.reset(td.update({"_reset": mask.unsqueeze(-1)}))
    after = env.task.chooser.commitment.lock
    assert torch.equal(after[1:], before[1:])
    again = HerdDrivingEnv(scenario, 4, RandomCommitChooser(scenario.goal_radius, seed=3), decision_steps=1, seed=0)
    again.reset()
    assert torch.equal(again.task.selected, first)


def test_random_chooser_needs_a_positive_goal_radius() -> None:
    with pytest.raises(ValueError, match="goal_radius=0.0 is out of range"):
        RandomCommitChooser(0.0)
