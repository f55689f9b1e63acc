"""Commitment (option-style selection, issue 13): a herder holds a target chosen outside the goal
until that target is inside, in the task, the env's action mask, the masked actor, the policy
file and the deployed hierarchy."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torch.distributions import Categorical
from torchrl.envs.utils import check_env_specs

from shepherd.controllers import HierarchicalController
from shepherd.envs import SelectionEnv
from shepherd.models.selection import MaskedLogits, SelectionActor, SelectionPolicy
from shepherd.physics import PhysicsParams, ScenarioParams
from shepherd.policy_io import driving_blob, driving_arch, load_hierarchy, save_hierarchy
from shepherd.tasks.commitment import Commitment


def _targets(*radii: float) -> torch.Tensor:
    """One env, targets on the x axis at these distances from the goal centre (m)."""
    return torch.tensor([[[r, 0.0] for r in radii]])


def test_a_choice_outside_the_goal_is_held_until_that_target_is_inside() -> None:
    c = Commitment(goal_radius=5.0)
    outside = _targets(10.0, 12.0, 2.0)
    assert c.choose(torch.tensor([[0, 2]]), outside).tolist() == [[0, 2]]
    assert c.lock.tolist() == [[0, -1]], "target 2 is inside: choosing it commits to nothing"
    # herder 0 is committed: a different choice is overridden; herder 1 is free and commits to target 1
    assert c.choose(torch.tensor([[1, 1]]), outside).tolist() == [[0, 1]]
    mask = c.action_mask(outside, 2)
    assert mask.tolist() == [[[True, False, False], [False, True, False]]]
    # target 0 enters the goal (5 m is inside: |T - c| <= rho_G): herder 0 is free, herder 1 still holds target 1
    moved = _targets(5.0, 12.0, 2.0)
    assert c.held(moved, 2).tolist() == [[-1, 1]]
    assert c.action_mask(moved, 2).tolist() == [[[True, True, True], [False, True, False]]]
    assert c.choose(torch.tensor([[2, 0]]), moved).tolist() == [[2, 1]]
    c.reset(torch.tensor([True]))
    assert c.lock.tolist() == [[-1, -1]]


def test_commitments_are_per_environment_and_follow_keep() -> None:
    c = Commitment(goal_radius=1.0)
    targets = torch.tensor([[[3.0, 0.0], [0.0, 4.0]], [[0.1, 0.0], [0.0, 9.0]], [[7.0, 7.0], [0.2, 0.0]]])
    pursued = c.choose(torch.tensor([[0, 1], [0, 1], [1, 0]]), targets)
    assert pursued.tolist() == [[0, 1], [0, 1], [1, 0]]
    assert c.lock.tolist() == [[0, 1], [-1, 1], [-1, 0]]
    c.keep(torch.tensor([2, 0]))
    assert c.lock.tolist() == [[-1, 0], [0, 1]]
    # only the deciding environments take new commitments (a hierarchy with decision_interval > 0)
    c.reset(None)
    c.choose(torch.tensor([[1, 1], [0, 0]]), targets[[2, 0]], deciding=torch.tensor([False, True]))
    assert c.lock.tolist() == [[-1, -1], [0, 0]]
    with pytest.raises(ValueError, match="goal_radius"):
        Commitment(0.0)


def test_masked_actor_gives_a_committed_herder_its_target_with_log_prob_zero_and_no_gradient() -> None:
    torch.manual_seed(0)
    net = MaskedLogits(SelectionActor(2, 5, [16], 25.0, "raw"))
    obs = torch.randn(3, 2, 14) * 10
    mask = torch.ones(3, 2, 5, dtype=torch.bool)
    mask[:, 0] = torch.nn.functional.one_hot(torch.tensor([4, 1, 0]), 5).bool()  # herder 0 committed
    dist = Categorical(logits=net(obs, mask))
    sample = dist.sample((200,))
    assert (sample[:, :, 0] == torch.tensor([4, 1, 0])).all()
    logp = dist.log_prob(torch.tensor([[4, 2], [1, 2], [0, 2]]))
    assert torch.equal(logp[:, 0], torch.zeros(3))
    logp[:, 0].sum().backward()
    assert all(p.grad is None or torch.count_nonzero(p.grad) == 0 for p in net.parameters())


def test_selection_env_with_commitment_overrides_a_committed_herders_action(shipped_driver) -> None:
    scenario = ScenarioParams(physics=PhysicsParams(dt=0.05, alpha=0.0))
    env = SelectionEnv(scenario, 4, shipped_driver("driving_ppo"), decision_steps=2, commit=True, seed=3)
    check_env_specs(env)
    td = env.reset()
    assert td["herders", "action_mask"].all(), "every herder starts free"
    outside = (td["target_pos"] - td["goal_center"].unsqueeze(-2)).norm(dim=-1) > scenario.goal_radius
    first = outside.float().argmax(dim=-1)  # an outside target per env
    td.set(("herders", "action"), first.unsqueeze(-1).expand(4, 2).clone())
    td = env.step(td)["next"]
    mask = td["herders", "action_mask"]
    still_out = (td["target_pos"] - td["goal_center"].unsqueeze(-2)).norm(dim=-1).gather(1, first.unsqueeze(-1))
    held = still_out.squeeze(-1) > scenario.goal_radius
    assert held.any(), "some env must still hold its target for the checks below to mean anything"
    for b in range(4):
        if held[b]:
            assert mask[b].sum(-1).tolist() == [1, 1] and mask[b, :, first[b]].all()
    # an action that disagrees with the commitment is replaced by it
    lock = env.task.commitment.lock.clone()
    td.set(("herders", "action"), (first.unsqueeze(-1).expand(4, 2) + 1) % 5)
    env.step(td)
    pursued = env.task.commitment.lock
    assert torch.equal(pursued[held], lock[held])


class _Fixed:
    """A selector that always chooses ``choice``, with the network of ``policy`` (what the
    controller reads of it, e.g. whether it takes velocities)."""

    def __init__(self, policy: SelectionPolicy, choice: list[list[int]]):
        self.net, self.choice = policy.net, torch.tensor(choice)

    def __call__(self, obs: torch.Tensor, **kw) -> torch.Tensor:
        return self.choice


def test_hierarchy_file_records_commitment_and_the_controller_commits(tmp_path: Path, shipped_driver) -> None:
    driver = shipped_driver("driving_ppo")
    actor = SelectionActor(2, 5, [16], 25.0, "raw")
    arch = {"n_herders": 2, "n_targets": 5, "hidden": [16], "scale": 25.0, "features": "raw", "commit": True}
    blob = driving_blob(driver, driving_arch([64] * 5, "relative", 12.0, 25.0))
    save_hierarchy(SelectionPolicy("mappo", actor), arch, blob, tmp_path / "h.pt")
    selector, drv = load_hierarchy(tmp_path / "h.pt")
    assert selector.commit is True
    scenario = ScenarioParams()
    ctrl = HierarchicalController(scenario, selector, drv)
    assert ctrl.commitment is not None
    herders = torch.zeros(1, 2, 2)
    targets = torch.tensor([[[10.0, 0.0], [0.0, 12.0], [-9.0, 0.0], [0.0, -8.0], [1.0, 1.0]]])
    td = TensorDict({"herders": TensorDict({"observation": torch.zeros(1, 2, 14)}, batch_size=(1, 2))}, batch_size=(1,))
    ctrl.selector = _Fixed(selector, [[0, 1]])  # both pick targets outside the goal: both commit
    assert ctrl._decide(herders, targets, td).tolist() == [[0, 1]]
    ctrl.selector = _Fixed(selector, [[4, 4]])  # whatever the selector now prefers...
    assert ctrl._decide(herders, targets, td).tolist() == [[0, 1]], "...the committed herders keep their targets"
    ctrl.reset(None)
    assert ctrl._decide(herders, targets, td).tolist() == [[4, 4]], "after a reset both are free again"
    arch["commit"] = "yes"
    save_hierarchy(SelectionPolicy("mappo", actor), arch, blob, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="arch.commit"):
        load_hierarchy(tmp_path / "bad.pt")
