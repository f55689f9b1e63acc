"""algo.value_norm: the critic predicts standardised values, fitted once to the first batch's
value targets, with its loss in those units; the standardisation survives a checkpoint."""

from __future__ import annotations

import pytest
import torch

from shepherd.algorithms.base import expand_done
from shepherd.experiment.builders import build_training


def _batch(setup, frames: int):
    from torchrl.collectors import Collector

    collector = Collector(setup.env, setup.learner.policy, frames_per_batch=frames, total_frames=-1,
                          auto_register_policy_transforms=False)
    try:
        return next(iter(collector))
    finally:
        collector.shutdown()


def test_the_critic_is_standardised_by_the_first_batch_and_keeps_it_through_a_checkpoint(train_cfg) -> None:
    setup = build_training(train_cfg("mappo", "algo.value_norm=true", "algo.reward.k_t=10.0"))
    learner = setup.learner
    a = setup.algo_cfg
    batch = _batch(setup, a.num_envs * a.rollout_steps)
    scale = learner.value_scale
    assert not bool(scale.fitted) and float(scale.loc) == 0.0 and float(scale.scale) == 1.0
    # what fit() standardises by: the first batch's value targets under the untouched critic
    expect = batch.clone()
    expand_done(expect)  # as update() does before GAE
    with torch.no_grad():
        learner.gae(expect)
    targets = expect.get("value_target")
    assert float(targets.std()) > 1.0  # k_t = 10: returns far from the critic's start at 0
    learner.update(batch)
    assert bool(scale.fitted)
    assert float(scale.loc) == pytest.approx(float(targets.mean()), rel=1e-5)
    assert float(scale.scale) == pytest.approx(float(targets.std()), rel=1e-5)
    assert float(learner.loss.critic_coeff) == pytest.approx(a.critic_coeff / float(targets.std()) ** 2, rel=1e-5)
    # the critic the loss and GAE call is loc + scale x the network's output
    obs = batch.get(("herders", "observation"))[:, 0]
    with torch.no_grad():
        raw = learner.critic_net(obs)
        assert torch.allclose(learner.critic(batch[:, 0].clone()).get(("herders", "state_value")),
                              scale.loc + scale.scale * raw)
    # a fresh learner given the checkpoint's state has the same standardisation and loss weight
    fresh = build_training(train_cfg("mappo", "algo.value_norm=true", "algo.reward.k_t=10.0")).learner
    fresh.load_state_dict(learner.state_dict())
    assert bool(fresh.value_scale.fitted)
    assert float(fresh.value_scale.scale) == float(scale.scale) and float(fresh.value_scale.loc) == float(scale.loc)
    assert float(fresh.loss.critic_coeff) == float(learner.loss.critic_coeff)


def test_without_value_norm_the_critic_is_the_network_itself(train_cfg) -> None:
    learner = build_training(train_cfg("mappo")).learner
    assert learner.value_scale is None and "value_scale" not in learner.state_dict()
    assert learner.critic.module is learner.critic_net
