"""The shared per-herder reward dispatch used by the TorchRL and PettingZoo envs."""

import pytest
import torch

from shepherd.physics import ScenarioParams, ShepherdSim
from shepherd.tasks.rewards import OBJECTIVES, RewardParams, driving_reward, herder_rewards


def test_driving_reward_without_selection_scores_each_herder_against_its_nearest_target() -> None:
    sim = ShepherdSim(ScenarioParams(n_herders=2, n_targets=3), 1)
    sim.reset(herders=torch.tensor([[[10.0, 0.0], [-10.0, 0.0]]]),
              targets=torch.tensor([[[0.0, 20.0], [-12.0, 0.0], [11.0, 1.0]]]))
    r = RewardParams(objective="driving")
    got = herder_rewards(sim, r, None)
    driven = sim.targets[:, [2, 1]]  # herder 0 is nearest to target 2, herder 1 to target 1
    expected = driving_reward(sim.herders, driven, sim.last_u, sim.goal_center(), 5.0, r)
    torch.testing.assert_close(got, expected)
    # an explicit selection wins over the nearest-target default
    chosen = herder_rewards(sim, r, torch.tensor([[0, 0]]))
    torch.testing.assert_close(chosen, driving_reward(sim.herders, sim.targets[:, [0, 0]], sim.last_u,
                                                      sim.goal_center(), 5.0, r))
    assert not torch.allclose(chosen, got)


def test_unknown_objective_is_rejected_at_construction() -> None:
    assert OBJECTIVES == ("driving", "selection")
    assert RewardParams().objective == "selection"
    with pytest.raises(ValueError, match="objective='foo'"):
        RewardParams(objective="foo")


def test_driving_progress_is_the_decrease_of_approach_plus_excess_on_the_chosen_target() -> None:
    """Hand-computed, goal radius 5 m: herder 0 drives target 1 from (0, 20) to (0, 17) while it
    closes in from 4 m to 2 m behind; herder 1 drives target 0, already inside, and backs off 1 m."""
    from shepherd.tasks.rewards import driving_progress

    h0 = torch.tensor([[[0.0, 24.0], [3.0, 0.0]]])
    t0 = torch.tensor([[[1.0, 0.0], [0.0, 20.0]]])
    h1 = torch.tensor([[[0.0, 19.0], [4.0, 0.0]]])
    t1 = torch.tensor([[[1.0, 0.0], [0.0, 17.0]]])
    got = driving_progress(h0, t0, h1, t1, torch.tensor([[1, 0]]), 5.0)
    # herder 0: (4 + 15) - (2 + 12) = 5 m; herder 1: (2 + 0) - (3 + 0) = -1 m
    torch.testing.assert_close(got, torch.tensor([[5.0, -1.0]]))


def test_herd_task_adds_k_p_times_progress_to_its_reward() -> None:
    """k_p adds k_p x progress over the step, with the targets chosen before it, to the level terms."""
    from shepherd.envs import HerdDrivingEnv
    from shepherd.tasks.commitment import RandomCommitChooser
    from shepherd.tasks.rewards import driving_progress

    scenario = ScenarioParams()
    rewards = {}
    for k_p in (0.0, 2.0):
        r = RewardParams(objective="driving", k_t=0.01, k_p=k_p)
        env = HerdDrivingEnv(scenario, 3, RandomCommitChooser(scenario.goal_radius, seed=1), decision_steps=1,
                             reward=r, seed=4)
        td = env.reset()
        c = td["goal_center"].unsqueeze(-2)
        before = (td["herder_pos"] - c, td["target_pos"] - c)
        sel = env.task.selected.clone()
        td[("herders", "action")] = torch.full((3, 2, 2), 5.0)
        nxt = env.step(td)["next"]
        c1 = nxt["goal_center"].unsqueeze(-2)
        after = (nxt["herder_pos"] - c1, nxt["target_pos"] - c1)
        rewards[k_p] = nxt[("herders", "reward")].squeeze(-1)
    progress = driving_progress(*before, *after, sel, scenario.goal_radius)
    assert progress.abs().max() > 0.01
    torch.testing.assert_close(rewards[2.0] - rewards[0.0], 2.0 * progress)
