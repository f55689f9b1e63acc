"""Controllers: the registry, and P2P's decision schedule and the helpers other rooms reuse
(its target choice without empty sectors, the chased point, polar driving)."""

from __future__ import annotations

import torch

from shepherd.controllers import CONTROLLERS, P2PController, P2PParams, chased_or_centroid, p2p_targets, polar_driving
from shepherd.physics import PhysicsParams, ScenarioParams


def test_registry_names_every_controller() -> None:
    assert set(CONTROLLERS) == {"p2p", "lama", "pierson_schwager", "ppo", "dqn", "mappo", "dqn_ps", "mappo_paper",
                                "dqn_ps_paper", "mappo_scratch", "random_commit"}


def test_p2p_holds_its_selection_for_decision_interval() -> None:
    """P2P re-selects every ``decision_interval`` s (its DecisionSchedule), whatever the state does in between."""
    scenario = ScenarioParams(physics=PhysicsParams(dt=0.05))
    ctrl = P2PController(scenario, P2PParams(decision_interval=0.15))
    assert ctrl.schedule.decision_steps == 3
    g = torch.Generator().manual_seed(0)
    herders, targets = torch.randn(4, 2, 2, generator=g) * 10, torch.randn(4, 5, 2, generator=g) * 10
    picks = []
    for k in range(5):
        _, sel = ctrl.act(herders, targets, torch.zeros(4, 2), None)
        picks.append(sel.clone())
        if k in (0, 3):
            assert torch.equal(sel, ctrl.select(herders, targets)), k
        targets = torch.randn(4, 5, 2, generator=g) * 10  # a new herd: only a due decision may see it
    assert torch.equal(picks[0], picks[1]) and torch.equal(picks[1], picks[2])
    assert torch.equal(picks[3], picks[4]) and not torch.equal(picks[2], picks[3])
    ctrl.reset(torch.tensor([True, False, False, False]))  # a reset env decides at its next step
    assert ctrl.schedule.due(4, 2, herders.device).tolist() == [True, False, False, False]


def test_p2p_targets_and_chased_or_centroid() -> None:
    # herders on the +x and -x axes; every target on the +x side: herder 1's sector is empty
    herders = torch.tensor([[[10.0, 0.0], [-10.0, 0.0]]])
    targets = torch.tensor([[[6.0, 1.0], [20.0, -2.0], [8.0, 3.0]]])
    p2p = P2PController(ScenarioParams(n_herders=2, n_targets=3))
    assert p2p.select(herders, targets).tolist() == [[1, -1]]
    assert p2p_targets(p2p, herders, targets).tolist() == [[1, 1]]  # the farthest target overall
    chased = chased_or_centroid(targets, torch.tensor([[2, -1]]))
    torch.testing.assert_close(chased, torch.tensor([[[8.0, 3.0], [34.0 / 3, 2.0 / 3]]]))
    u = polar_driving(herders, chased, p2p.scenario)
    assert u.shape == (1, 2, 2) and u.abs().max() <= p2p.scenario.physics.v_h + 1e-5


def test_controller_driver_runs_a_hierarchys_selector_over_another_driver() -> None:
    """controller.driver: the stored selector, another driving policy under it; a policy of the
    wrong kind, or none, is a one-line error naming controller.driver."""
    import pytest

    from shepherd.config import ConfigError
    from shepherd.controllers import make_controller
    from shepherd.policy_io import load_driving_policy, shipped_policy_path

    scenario = ScenarioParams()
    stored = make_controller("mappo_paper", scenario)  # stored over driving_ppo
    other = make_controller({"name": "mappo_paper", "driver": "driving_herd"}, scenario)
    want = load_driving_policy(shipped_policy_path("driving_herd")).state_dict()
    got, before = other.driver.state_dict(), stored.driver.state_dict()
    assert all(torch.equal(got[k], want[k]) for k in want)
    assert not all(torch.equal(before[k], want[k]) for k in want)
    assert all(torch.equal(p, q) for p, q in zip(other.selector.net.state_dict().values(),
                                                 stored.selector.net.state_dict().values()))
    for bad, why in (("selection_mappo", "not a shepherd.driving.v1 file"), ("no_such_driver", "neither a file")):
        with pytest.raises(ConfigError, match=f"^controller.driver=.*{why}"):
            make_controller({"name": "mappo", "driver": bad}, scenario)


def test_topological_hierarchy_runs_over_its_scaling_driver_only_at_scale() -> None:
    """An MLP hierarchy (controller=mappo_paper, N=2, M=5) under topological sensing (level=scaling's
    sensed_targets) runs over controller.scaling_driver, which replaces controller.driver there; at
    N=2, M=5 it runs over controller.driver or the stored driver, and with scaling_driver=null over
    those at scale too; a bad name is a one-line error naming controller.scaling_driver."""
    import pytest

    from shepherd.config import ConfigError
    from shepherd.controllers import make_controller
    from shepherd.policy_io import load_driving_policy, shipped_policy_path

    def weights(name: str) -> dict:
        return load_driving_policy(shipped_policy_path(name)).state_dict()

    def same(ctrl, name: str) -> bool:
        want, got = weights(name), ctrl.driver.state_dict()
        return want.keys() == got.keys() and all(torch.equal(got[k], want[k]) for k in want)

    scale, small = ScenarioParams(n_herders=5, n_targets=50, sensed_targets=5), ScenarioParams()
    bc = {"name": "mappo_paper", "scaling_driver": "driving_herd_bc"}
    assert not getattr(make_controller("mappo_paper", scale).selector.net, "size_agnostic", False)  # an MLP selector
    assert same(make_controller("mappo_paper", scale), "driving_ppo")  # its preset: scaling_driver null
    at_scale = make_controller(bc, scale)
    assert same(at_scale, "driving_herd_bc") and not same(at_scale, "driving_ppo")
    assert same(make_controller(bc, small), "driving_ppo")  # 2x5: the stored driver
    both = {**bc, "driver": "driving_herd"}
    assert same(make_controller(both, scale), "driving_herd_bc")  # scaling_driver replaces driver at scale
    assert same(make_controller(both, small), "driving_herd")  # and driver drives everywhere else
    assert same(make_controller({**both, "scaling_driver": None}, scale), "driving_herd")  # null: as driver
    with pytest.raises(ConfigError, match="^controller.scaling_driver=.*neither a file"):
        make_controller({"name": "mappo_paper", "scaling_driver": "no_such_driver"}, scale)
    make_controller({"name": "mappo_paper", "scaling_driver": "no_such_driver"}, small)  # not read at 2x5


def test_set_hierarchy_drives_with_the_goal_aware_driver_only_at_the_scaling_levels() -> None:
    """controller=mappo (the set selector) at a scaling level (level.sensed_targets set) runs over
    controller.scaling_driver, driving_herd_goal, told the scenario's goal radius, even with
    controller.driver set; at N=2, M=5 it keeps the stored driver (driving_herd_velocity) or
    controller.driver, and with scaling_driver=null those drive at scale too."""
    from shepherd.controllers import make_controller
    from shepherd.policy_io import load_driving_policy, shipped_policy_path

    def same(ctrl, name: str) -> bool:
        want, got = load_driving_policy(shipped_policy_path(name)).state_dict(), ctrl.driver.state_dict()
        return want.keys() == got.keys() and all(torch.equal(got[k], want[k]) for k in want)

    scale = ScenarioParams(n_herders=10, n_targets=100, start_radius=35.36, goal_radius=14.14, sensed_targets=5)
    ctrl = make_controller("mappo", scale)
    assert same(ctrl, "driving_herd_goal") and ctrl.driver.goal_aware
    assert same(make_controller("mappo", ScenarioParams()), "driving_herd_velocity")  # 2x5: the stored driver
    assert not same(make_controller("mappo", ScenarioParams()), "driving_herd_goal")
    assert same(make_controller({"name": "mappo", "scaling_driver": None}, scale), "driving_herd_velocity")
    assert same(make_controller({"name": "mappo", "driver": "driving_herd_bc"}, scale), "driving_herd_goal")
    assert same(make_controller({"name": "mappo", "driver": "driving_herd_bc"}, ScenarioParams()), "driving_herd_bc")
    assert same(make_controller({"name": "mappo", "driver": "driving_herd_bc", "scaling_driver": None}, scale),
                "driving_herd_bc")
    # the driver reads the scenario's radius: its velocities at the same (H, T) differ between goals
    h, t = torch.tensor([[0.0, -12.0]]), torch.tensor([[0.0, -11.0]])
    assert not torch.allclose(ctrl.driver(h, t, 14.14), ctrl.driver(h, t, 5.0))


def test_default_preset_is_the_set_selector_paired_with_the_velocity_driver_with_separation() -> None:
    """controller=mappo: selection_mappo_set's selector weights (shepherd.experiment.pair) over
    driving_herd_velocity (which reads the chased target's velocity), herders kept 1 m apart, deciding every 0.05 s; controller.driver and
    controller.herder_separation swap the driver under the same weights and change the distance;
    the MLP presets keep no separation; a negative distance is refused with the key and the range."""
    from shepherd.config import ConfigError
    from shepherd.controllers import make_controller
    from shepherd.policy_io import load_driving_policy, load_hierarchy, shipped_policy_path

    plain = make_controller("mappo", ScenarioParams())
    assert plain.name == "mappo" and plain.separation == 1.0
    assert plain.schedule.decision_steps == 5  # 0.05 s at dt = 0.01
    trained, trained_driver = load_hierarchy(shipped_policy_path("selection_mappo_set"))
    want = trained.state_dict()
    assert want.keys() == plain.selector.state_dict().keys()
    assert all(torch.equal(plain.selector.state_dict()[k], v) for k, v in want.items())
    robust = load_driving_policy(shipped_policy_path("driving_herd_velocity")).state_dict()
    assert all(torch.equal(plain.driver.state_dict()[k], v) for k, v in robust.items())
    assert plain.driver.reads_velocity
    # paired: not the driver the selector trained over (driving_herd_scratch)
    assert not all(torch.equal(trained_driver.state_dict()[k], v) for k, v in robust.items())
    assert not plain.driver.goal_aware
    goal_cfg = {"name": "mappo", "driver": "driving_herd_goal", "herder_separation": 2.0}
    over_goal = make_controller(goal_cfg, ScenarioParams())
    assert over_goal.separation == 2.0 and over_goal.driver.goal_aware
    goal = load_driving_policy(shipped_policy_path("driving_herd_goal")).state_dict()
    assert all(torch.equal(over_goal.driver.state_dict()[k], v) for k, v in goal.items())
    assert all(torch.equal(over_goal.selector.state_dict()[k], v) for k, v in want.items())
    assert make_controller("mappo_paper", ScenarioParams()).separation == 0.0
    assert make_controller("dqn_ps", ScenarioParams()).separation == 0.0
    try:
        make_controller({"name": "mappo", "herder_separation": -1.0}, ScenarioParams())
    except ConfigError as err:
        assert str(err) == "controller.herder_separation=-1.0 is out of range: allowed >= 0"
    else:
        raise AssertionError("a negative herder_separation was accepted")


def test_hierarchy_filters_its_drivers_velocities_through_the_separation() -> None:
    """What the hierarchy writes is the driver's velocity for the chosen targets, less any component
    towards a herder nearer than controller.herder_separation."""
    from tensordict import TensorDict

    from shepherd.controllers import make_controller
    from shepherd.tasks.separation import separate
    from shepherd.tasks import drive_selected
    from shepherd.tasks.base import herder_observations, observation_permutation

    sc = ScenarioParams()
    # an MLP selector (it reads the env's observation) over the goal-aware driver, herders 2 m apart
    ctrl = make_controller({"name": "mappo_paper", "driver": "driving_herd_goal", "herder_separation": 2.0}, sc)
    g = torch.Generator().manual_seed(0)
    targets = torch.randn(64, 5, 2, generator=g) * 10
    herders = targets[:, :1] + torch.randn(64, 2, 2, generator=g) * 0.8  # both near target 0, often < 2 m apart
    obs = herder_observations(herders, targets, observation_permutation(2, herders.device))
    td = TensorDict({("herders", "observation"): obs}, batch_size=[64])
    u, sel = ctrl.act(herders, targets, torch.zeros(64, 2), td)
    raw = drive_selected(ctrl.driver, herders, targets, sel, sc.goal_radius)
    torch.testing.assert_close(u, separate(herders, raw, 2.0, sc.physics.v_h))
    near = (herders[:, 0] - herders[:, 1]).norm(dim=-1) < 2.0
    assert near.any() and not torch.allclose(u[near], raw[near])
    closing = ((u[:, 0] - u[:, 1]) * (herders[:, 0] - herders[:, 1])).sum(-1)  # d|H0 - H1|^2/dt / 2
    assert (closing[near] >= -1e-4).all()


def test_held_chase_equals_chased_or_centroid_as_choices_change() -> None:
    """HeldChase caches the gather index per choice tensor; every step it must give
    chased_or_centroid's values, with and without a herder that has no target."""
    from shepherd.controllers.heuristics import HeldChase, chased_or_centroid

    g = torch.Generator().manual_seed(2)
    chase = HeldChase()
    held = torch.tensor([[0, 3], [4, 1]])
    for selected in (held, held, torch.tensor([[-1, 2], [1, 1]]), torch.tensor([[2, -1], [-1, -1]])):
        for _ in range(2):  # the same choices held over steps while the targets move
            targets = torch.randn(2, 5, 2, generator=g)
            assert torch.equal(chase(targets, selected), chased_or_centroid(targets, selected))
