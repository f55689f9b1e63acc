"""The selector's lookahead (controllers/lookahead.py): targets shifted by ``seconds`` of their
finite-difference velocity, only once the herd has been gathered, with per-environment state that
follows the evaluator's resets and dropped episodes; and its wiring into the hierarchies."""

from __future__ import annotations

import math

import pytest
import torch

from shepherd.controllers.lookahead import Lookahead, check_lookahead
from shepherd.physics import ScenarioParams

DT, RHO, TAU = 0.01, 5.0, 0.25


def test_lookahead_shifts_by_the_last_step_velocity_once_the_herd_is_gathered() -> None:
    look = Lookahead(TAU, DT, RHO)
    # env 0: both targets inside; env 1: one at 6 m, outside the 5 m goal
    t0 = torch.tensor([[[1.0, 0.0], [0.0, -2.0]], [[6.0, 0.0], [0.0, 1.0]]])
    torch.testing.assert_close(look(t0), t0)  # no velocity yet: nothing moves
    step = torch.tensor([[[0.03, 0.0], [0.0, -0.01]], [[-0.02, 0.01], [0.0, 0.0]]])  # m per 0.01 s step
    t1 = t0 + step
    want = t1.clone()
    want[0] += TAU * step[0] / DT  # 3 m/s and 1 m/s: shifted by 0.75 m and 0.25 m
    torch.testing.assert_close(look(t1), want)  # env 1 is not gathered (5.98 m): as it is
    t2 = torch.tensor([[[9.0, 0.0], [0.0, 0.0]], [[4.0, 0.0], [0.0, 1.0]]])  # env 0 leaves; env 1 gathers
    want = t2 + TAU * (t2 - t1) / DT  # once gathered, shifted for the rest of the episode
    torch.testing.assert_close(look(t2), want)


def test_lookahead_forgets_reset_environments_and_follows_the_kept_ones() -> None:
    look = Lookahead(TAU, DT, RHO)
    t0 = torch.zeros(3, 1, 2) + torch.tensor([1.0, 0.0])  # all gathered
    look(t0)
    look.reset(torch.tensor([False, True, False]))
    t1 = t0 + torch.tensor([0.01, 0.0])
    out = look(t1)
    torch.testing.assert_close(out[[0, 2]], t1[[0, 2]] + torch.tensor([TAU, 0.0]))  # 1 m/s for 0.25 s
    torch.testing.assert_close(out[1], t1[1])  # reset: no velocity at its first step
    look.keep(torch.tensor([2, 1]))  # episode 0 ended; the batch now holds old rows 2 and 1
    t2 = t1[[2, 1]] + torch.tensor([[[0.0, 0.02]], [[0.0, -0.01]]])
    torch.testing.assert_close(look(t2), t2 + torch.tensor([[[0.0, 0.5]], [[0.0, -0.25]]]))
    look.reset()
    torch.testing.assert_close(look(t2), t2)  # a full reset forgets everything


@pytest.mark.parametrize("bad", [-0.1, 2.5, math.inf, math.nan])
def test_lookahead_refuses_values_outside_0_to_2_seconds_by_key(bad: float) -> None:
    with pytest.raises(ValueError, match=r"^controller\.lookahead=.* is out of range: allowed 0 to 2 \(seconds"):
        check_lookahead(bad, "controller.lookahead")
    assert check_lookahead(0, "k") == 0.0 and check_lookahead(2, "k") == 2.0


def test_set_hierarchy_selects_from_the_shifted_targets_and_drives_the_real_ones() -> None:
    """controller=mappo (the set selector) with controller.lookahead=0.25 looks 0.25 s ahead: at its
    second step its choice is the selector's on the observation of the shifted targets, and the
    velocity is the driver's for the targets where they are (through its 1 m separation); no preset
    looks ahead; a value out of range is one line naming the key; the 2x5 MLP selector under
    topological sensing refuses it, the set selector takes it there."""
    from shepherd.config import ConfigError
    from shepherd.controllers import make_controller
    from shepherd.tasks import drive_selected
    from shepherd.tasks.base import herder_observations, observation_permutation
    from shepherd.tasks.separation import separate

    sc = ScenarioParams()
    ahead = {"name": "mappo", "lookahead": TAU}
    assert make_controller(ahead, sc).lookahead.seconds == TAU
    assert make_controller({**ahead, "lookahead": 0}, sc).lookahead is None
    for name in ("mappo", "mappo_scratch", "dqn_ps"):
        assert make_controller(name, sc).lookahead is None, name
    ctrl = make_controller({**ahead, "decision_interval": 0.0}, sc)  # decides every step
    assert ctrl.separation == 1.0
    g = torch.Generator().manual_seed(3)
    t0 = torch.randn(256, 5, 2, generator=g) * 1.5
    t0 = t0 * (4.0 / t0.norm(dim=-1, keepdim=True).clamp_min(4.0))  # every target inside the 5 m goal
    herders = torch.randn(256, 2, 2, generator=g) * 6
    ctrl.reset()
    ctrl.act(herders, t0, torch.zeros(256, 2), {"target_vel": torch.zeros_like(t0)})
    velocity = torch.randn(256, 5, 2, generator=g) * 3  # m/s
    t1 = t0 + velocity * sc.physics.dt
    # the driver reads the chased target's velocity (the env's target_vel), the lookahead its own estimate
    u, sel = ctrl.act(herders, t1, torch.zeros(256, 2), {"target_vel": velocity})
    seen = t1 + TAU * velocity
    want = ctrl.selector(herder_observations(herders, seen, observation_permutation(2, herders.device)))
    assert torch.equal(sel, want)
    unshifted = ctrl.selector(herder_observations(herders, t1, observation_permutation(2, herders.device)))
    assert not torch.equal(sel, unshifted)  # the shift changes some choices
    raw = drive_selected(ctrl.driver, herders, t1, sel, ctrl.driver_goal_radius, velocity)
    torch.testing.assert_close(u, separate(herders, raw, 1.0, sc.physics.v_h))
    with pytest.raises(ConfigError, match=r"^controller\.lookahead=3\.0 is out of range: allowed 0 to 2"):
        make_controller({**ahead, "lookahead": 3}, sc)
    scale = ScenarioParams(n_herders=5, n_targets=50, sensed_targets=5)
    with pytest.raises(ConfigError, match=r"^controller\.lookahead=0\.25 needs a selector that reads the targets"):
        make_controller({"name": "mappo_paper", "lookahead": TAU}, scale)
    assert make_controller(ahead, scale).lookahead.seconds == TAU


@pytest.mark.parametrize("name", ["dqn_ps"])  # the MLP selector whose choices vary with the targets
def test_mlp_hierarchy_with_a_lookahead_reads_the_observation_it_builds(name: str) -> None:
    """At its first step (no velocity yet) an MLP hierarchy with a lookahead chooses exactly as
    without one, from the observation it builds instead of the env's: the two layouts agree."""
    from tensordict import TensorDict

    from shepherd.controllers import make_controller
    from shepherd.tasks.base import herder_observations, observation_permutation

    sc = ScenarioParams()
    g = torch.Generator().manual_seed(1)
    targets, herders = torch.randn(128, 5, 2, generator=g) * 3, torch.randn(128, 2, 2, generator=g) * 8
    obs = herder_observations(herders, targets, observation_permutation(2, herders.device))
    td = TensorDict({("herders", "observation"): obs}, batch_size=[128])
    plain, ahead = make_controller(name, sc), make_controller({"name": name, "lookahead": TAU}, sc)
    assert not getattr(plain.selector.net, "size_agnostic", False)  # an MLP: without a lookahead it reads td
    for c in (plain, ahead):
        c.reset()
    _, want = plain.act(herders, targets, torch.zeros(128, 2), td)
    _, got = ahead.act(herders, targets, torch.zeros(128, 2), TensorDict({}, batch_size=[128]))
    assert torch.equal(got, want)


def test_p2p_with_a_lookahead_picks_from_the_shifted_targets_and_drives_the_real_ones() -> None:
    """controller=p2p controller.lookahead=0.25: P2P's sector rule on the shifted targets, its polar
    driving on the targets where they are; 0 (the default) is Auletta et al.; out of range is one
    line naming the key."""
    from shepherd.config import ConfigError
    from shepherd.controllers import make_controller
    from shepherd.controllers.heuristics import chased_or_centroid, polar_driving

    sc = ScenarioParams()
    assert make_controller("p2p", sc).lookahead is None
    ctrl = make_controller({"name": "p2p", "lookahead": TAU, "decision_interval": 0.01}, sc)  # decides every step
    g = torch.Generator().manual_seed(5)
    t0 = torch.randn(256, 5, 2, generator=g) * 1.5
    t0 = t0 * (4.0 / t0.norm(dim=-1, keepdim=True).clamp_min(4.0))  # gathered
    herders = torch.randn(256, 2, 2, generator=g) * 8
    ctrl.reset()
    ctrl.act(herders, t0, torch.zeros(256, 2), None)
    velocity = torch.randn(256, 5, 2, generator=g) * 3
    t1 = t0 + velocity * sc.physics.dt
    u, sel = ctrl.act(herders, t1, torch.zeros(256, 2), None)
    assert torch.equal(sel, ctrl.select(herders, t1 + TAU * velocity))
    assert not torch.equal(sel, ctrl.select(herders, t1))  # the shift changes some choices
    torch.testing.assert_close(u, polar_driving(herders, chased_or_centroid(t1, sel), sc, ctrl.params))
    with pytest.raises(ConfigError, match=r"^controller\.lookahead=2\.5 is out of range: allowed 0 to 2"):
        make_controller({"name": "p2p", "lookahead": 2.5}, sc)
