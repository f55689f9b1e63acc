"""The evaluation protocol gives every episode the same result whatever batch it runs in, and its
TorchRL-free stepping is the env's stepping."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from shepherd.controllers import controller_config, make_controller
from shepherd.envs.shepherd_env import ShepherdEnv
from shepherd.experiment.evaluation import evaluate_controller
from shepherd.physics.initial import episode_initial_conditions
from shepherd.physics.noise import episode_keys
from shepherd.physics.simulator import ScenarioParams

# short episodes: some settle (and leave the batch early), some reach the horizon
SCENARIO = ScenarioParams(horizon=12.0, containment_time=3.0)  # both kinds of episode end, for P2P and the hierarchy


# (batch_size, workers): one batch, batches of 12 and 5 in this process, then in 2 or 3 forked workers
SPLITS = ((None, 1), (12, 1), (5, 1), (None, 2), (5, 3))
# the hierarchy's fast form: 12 shorter episodes, 7 of which settle (seed 2)
SHORT = ScenarioParams(horizon=9.0, containment_time=2.0)


@pytest.mark.parametrize("name, splits, scenario, episodes", [
    # the fast tier: batches of 5 in 3 workers, each of which runs two in turn (P2P); of 5 in 2 workers
    # (the hierarchy)
    ("p2p", ((None, 1), (5, 3)), SCENARIO, 20),
    ("mappo", ((None, 1), (5, 2)), SHORT, 12),
    pytest.param("p2p", SPLITS, SCENARIO, 20, marks=pytest.mark.slow),
    pytest.param("mappo", SPLITS, SCENARIO, 20, marks=pytest.mark.slow),
    # the lookahead's per-env state
    pytest.param({"name": "mappo", "lookahead": 0.25}, SPLITS, SCENARIO, 20, marks=pytest.mark.slow),
], ids=["p2p-two-splits", "mappo-two-splits", "p2p", "mappo", "mappo-lookahead"])
def test_per_episode_metrics_do_not_depend_on_the_batch_size_or_the_workers(name, splits, scenario, episodes):
    """Batches of all the episodes, of 12 and of 5, in this process or in 2 or 3 forked workers, give
    every episode the same metrics, and the same saved trajectories."""
    results = {}
    for batch_size, workers in splits:
        ctrl = make_controller(controller_config(name, "controller"), scenario, "controller")
        results[batch_size, workers] = evaluate_controller(ctrl, scenario, episodes, seed=2, batch_size=batch_size,
                                                           workers=workers, save_trajectories=True, progress=False)
    ref = results[None, 1]
    assert 0 < int(ref.per_episode["success"].sum()) < episodes  # both kinds of episode end are exercised
    for (batch_size, workers), res in results.items():
        for key, value in res.per_episode.items():
            assert torch.allclose(value.double(), ref.per_episode[key].double(), atol=1e-5, rtol=0, equal_nan=True), \
                f"{name}: {key} differs between batch_size={batch_size}, workers={workers} and one batch"
        for key in ("herders", "targets", "selected", "lengths"):
            assert np.array_equal(res.trajectories[key], ref.trajectories[key]), (batch_size, workers, key)
        assert np.array_equal(res.example["herders"], ref.example["herders"])


def test_workers_are_refused_below_one():
    ctrl = make_controller(controller_config("p2p", "controller"), SCENARIO, "controller")
    with pytest.raises(ValueError, match="workers=0"):
        evaluate_controller(ctrl, SCENARIO, 4, workers=0, progress=False)


@pytest.mark.parametrize("name", ["p2p", "mappo"])
def test_evaluator_steps_exactly_as_the_torchrl_env(name):
    """16 episodes (the evaluator's smallest batch) of 1.5 s: positions at every step agree bit for bit
    with a plain TorchRL loop over ShepherdEnv given the same starts and noise keys."""
    scenario = dataclasses.replace(SCENARIO, horizon=1.5)
    ids = torch.arange(16)
    ctrl = make_controller(controller_config(name, "controller"), scenario, "controller")
    res = evaluate_controller(ctrl, scenario, 16, seed=5, save_trajectories=True, progress=False)

    env = ShepherdEnv(scenario, 16)
    herders0, targets0 = episode_initial_conditions(5, ids, scenario.n_herders, scenario.n_targets,
                                                    scenario.start_radius)
    init = env.full_done_spec.zero().update({"init_herder_pos": herders0, "init_target_pos": targets0,
                                             "init_noise_key": episode_keys(5, ids)})
    td = env.reset(init)
    ctrl = make_controller(controller_config(name, "controller"), scenario, "controller")
    herders = [td["herder_pos"]]
    for _ in range(scenario.horizon_steps):
        td = env.step(ctrl(td))["next"]
        herders.append(td["herder_pos"])
    expected = torch.stack(herders, dim=1).numpy()
    assert np.array_equal(res.trajectories["herders"], expected)


def test_a_plain_callable_on_the_tensordict_gets_the_same_episodes():
    """A controller that is only a function of the env's TensorDict (no ``act``) runs through the
    evaluator's TensorDict path and sees the same episodes as the Controller it wraps."""
    scenario = dataclasses.replace(SCENARIO, horizon=8.0)
    direct = evaluate_controller(make_controller(controller_config("p2p", "controller"), scenario, "controller"),
                                 scenario, 6, seed=1, progress=False).per_episode
    inner = make_controller(controller_config("p2p", "controller"), scenario, "controller")

    def plain(td):
        return inner(td)

    wrapped = evaluate_controller(plain, scenario, 6, seed=1, progress=False).per_episode
    for key, value in direct.items():
        assert torch.allclose(value.double(), wrapped[key].double(), equal_nan=True), key


@pytest.mark.parametrize("name", ["p2p", "mappo"])
def test_the_records_do_not_depend_on_how_often_the_batch_syncs(name):
    """The rollout collects each step's records and writes them at every sync (every ``sync_every``
    steps, when ended episodes leave the batch): syncing at every step, every 7 and every 20 steps,
    with a horizon that is a multiple of neither, gives every episode the same length, choices
    (-1 after its end), increments, chi, jumps, series and held positions of episode 0. Episode 0
    ends early here, so the example rows leave the batch before the horizon."""
    from shepherd.experiment import evaluation as ev
    from shepherd.tasks import HerdingTask

    scenario = ScenarioParams(horizon=10.13, containment_time=1.0)
    ctrl = make_controller(controller_config(name, "controller"), scenario, "controller")
    episodes = torch.arange(17, 57)  # seed 0's episode 17 settles within 10 s under either controller
    recs = {}
    for every in (1, 7, 20):
        batch = ev._start_batch(ctrl, scenario, episodes, 0, None, "cpu", False, HerdingTask, None)
        with torch.inference_mode():
            recs[every] = ev._rollout(batch, "first", False, "", record_series=True, sync_every=every)
    ref = recs[1]
    lengths = ref["lengths"]
    assert 0 < int(lengths[0]) < scenario.horizon_steps and (lengths < scenario.horizon_steps).any()
    assert (lengths == scenario.horizon_steps).any()  # and some run to the horizon
    steps = int(lengths.max())
    for every, rec in recs.items():
        assert torch.equal(rec["lengths"], lengths) and torch.equal(rec["jumps"], ref["jumps"]), every
        assert torch.equal(rec["selected"][:, :steps], ref["selected"][:, :steps]), every
        # an episode's step records up to its end (the metrics read no further; an ended episode
        # may be stepped on until the next sync drops it), its held positions throughout
        mine = torch.arange(steps) < lengths.unsqueeze(-1)
        assert torch.equal(rec["increments"][:, :steps][mine], ref["increments"][:, :steps][mine]), every
        states = torch.arange(steps + 1) <= lengths.unsqueeze(-1)
        for key in ("inside", "chi", "mean_distance"):
            assert torch.equal(rec[key][:, : steps + 1][states], ref[key][:, : steps + 1][states]), (every, key)
        for key in ("herders", "targets"):
            assert torch.equal(rec[key][:, : steps + 1], ref[key][:, : steps + 1]), (every, key)
        after = torch.arange(rec["selected"].shape[1]) >= lengths.unsqueeze(-1)
        assert (rec["selected"][after] == -1).all()
        # episode 0's positions hold its last state after its end
        end = int(lengths[0])
        assert (rec["herders"][0, end:] == rec["herders"][0, end]).all()
