"""The hierarchical selection env: batched driving agrees with per-herder calls, rewards add up
over the decision_steps physics steps of a decision, episode ends are latched, specs check."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from shepherd.envs import SelectionEnv, ShepherdEnv
from shepherd.physics import PhysicsParams, ScenarioParams
from shepherd.tasks import RewardParams, drive_selected


@pytest.fixture
def driver(shipped_driver):
    return shipped_driver("driving_ppo")


@pytest.mark.parametrize("decision_steps", [1, 4])
def test_specs(driver, decision_steps: int) -> None:
    check_env_specs(SelectionEnv(ScenarioParams(), 4, driver, decision_steps=decision_steps, seed=0))


def test_one_decision_is_decision_steps_physics_steps_with_summed_reward(driver) -> None:
    scenario = ScenarioParams(physics=PhysicsParams(dt=0.05, alpha=0.0))
    sel_env = SelectionEnv(scenario, 3, driver, decision_steps=4, seed=7)
    twin = ShepherdEnv(scenario, 3, reward=RewardParams(objective="selection"), seed=7)
    td_sel, td_twin = sel_env.reset(), twin.reset()
    torch.testing.assert_close(td_sel["target_pos"], td_twin["target_pos"])
    choice = torch.tensor([[0, 1], [4, 4], [2, 3]])
    td_sel.set(("herders", "action"), choice)
    out = sel_env.step(td_sel)["next"]
    expected = torch.zeros(3)
    for _ in range(4):
        center = td_twin["goal_center"].unsqueeze(-2)
        u = drive_selected(driver, td_twin["herder_pos"] - center, td_twin["target_pos"] - center, choice)
        td_twin.set(("herders", "action"), u)
        td_twin = twin.step(td_twin)["next"]
        expected += td_twin["herders", "reward"][:, 0, 0]
    torch.testing.assert_close(out["herder_pos"], td_twin["herder_pos"])
    torch.testing.assert_close(out["target_pos"], td_twin["target_pos"])
    torch.testing.assert_close(out["herders", "reward"][:, :, 0], expected.unsqueeze(-1).expand(3, 2))


def test_episode_end_inside_a_decision_is_latched(driver) -> None:
    """Targets rest at the origin (no noise, herders far) while the goal slides away at 20 m/s:
    inside for t <= 0.25 s, so 2 steps of containment end the episode at t = 0.1 s; by the end of
    the 10-step (0.5 s) decision every target is outside. The end must stay latched and the
    reward must stop counting at the end."""
    from shepherd.physics import LinearGoal

    scenario = ScenarioParams(n_herders=2, n_targets=2, containment_time=0.1,
                              physics=PhysicsParams(dt=0.05, alpha=0.0, sigma=0.0))
    env = SelectionEnv(scenario, 2, driver, decision_steps=10, seed=0, goal=LinearGoal((0.0, 0.0), (20.0, 0.0)))
    td = env.reset(env.full_done_spec.zero().update({
        "init_herder_pos": torch.tensor([[[0.0, 300.0], [0.0, -300.0]]] * 2),
        "init_target_pos": torch.zeros(2, 2, 2)}))
    td.set(("herders", "action"), torch.zeros(2, 2, dtype=torch.long))
    out = env.step(td)["next"]
    assert (out["chi"] == 0).all(), "the targets have left the goal by the end of the decision"
    assert out["terminated"].all() and out["done"].all() and not out["truncated"].any()
    assert out["herders", "reward"].abs().max() == 0, "no reward is counted after the episode ended"


def test_bad_arguments(driver) -> None:
    with pytest.raises(ValueError, match="decision_steps"):
        SelectionEnv(ScenarioParams(), 2, driver, decision_steps=0)
    with pytest.raises(ValueError, match="reward.objective"):
        SelectionEnv(ScenarioParams(), 2, driver, reward=RewardParams(objective="driving"))
