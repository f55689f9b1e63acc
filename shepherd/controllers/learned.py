"""Trained policies as controllers: a driver for every herder (with P2P choosing its target
when there are several), and the paper's two-level hierarchy (a learned selector over a
learned driver). The files they load are read by :mod:`shepherd.policy_io`."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import Tensor

from shepherd.controllers.base import ScheduledController
from shepherd.controllers.heuristics import HeldChase, P2PController, P2PParams
from shepherd.controllers.lookahead import Lookahead
from shepherd.models.driving import DrivingPolicy
from shepherd.models.selection import SelectionPolicy
from shepherd.physics.simulator import ScenarioParams
from shepherd.tasks import DecisionSchedule, drive_selected
from shepherd.tasks.base import herder_observations, observation_permutation
from shepherd.tasks.commitment import CHOOSERS, Commitment, RandomCommitChooser
from shepherd.tasks.separation import check_separation, separate

if TYPE_CHECKING:  # the TorchRL env passes a TensorDict; evaluate.py a dict of the same keys
    from tensordict import TensorDictBase


def _follow(module: torch.nn.Module, device: torch.device) -> None:
    if next(module.parameters()).device != device:
        module.to(device)


def _target_velocities(td: TensorDictBase) -> Tensor:
    """The env's ``target_vel [B, M, 2]`` (m/s), which a velocity-aware driver reads."""
    velocities = td.get("target_vel", None)
    if velocities is None:  # at rest would be a silent, wrong input
        raise ValueError("this driver reads the chased target's velocity (features='relative_velocity'), and the "
                         "state it was given has no target_vel: allowed a caller that passes the env's raw state "
                         "(evaluate.py, train.py, the TorchRL env, the Robotarium transfer)")
    return velocities


class DrivingController(ScheduledController):
    """A trained driver for every herder. With one target it drives it; with several, each
    herder's target comes from P2P selection (Auletta et al.), re-decided every 0.3 s, or, with
    ``chooser="random"``, from a uniform draw the herder commits to until that target is inside
    the goal (:class:`~shepherd.tasks.commitment.RandomCommitChooser`; the draws restart from ``seed`` at
    every full reset). ``random`` is how a driver tuned with ``algo.chooser=random`` is validated:
    no heuristic anywhere."""

    def __init__(self, scenario: ScenarioParams, policy: DrivingPolicy, name: str = "driver",
                 chooser: str = "p2p", seed: int = 0):
        if chooser not in CHOOSERS:
            raise ValueError(f"chooser={chooser!r} is unknown: allowed one of {list(CHOOSERS)}")
        self.scenario, self.policy, self.name, self.chooser, self.seed = scenario, policy, name, chooser, int(seed)
        self.p2p = P2PController(scenario, P2PParams()) if chooser == "p2p" else None
        self.schedule = self.p2p.schedule if chooser == "p2p" else DecisionSchedule(1)
        self.random = RandomCommitChooser(scenario.goal_radius, self.seed) if chooser == "random" else None
        self.chase = HeldChase()

    def per_env_states(self) -> tuple:
        return (self.random,)

    @torch.no_grad()
    def act(self, herders: Tensor, targets: Tensor, center: Tensor, td: TensorDictBase) -> tuple[Tensor, Tensor]:
        b, n, _ = herders.shape
        _follow(self.policy, herders.device)
        if self.scenario.n_targets == 1:
            selected = torch.zeros(b, n, dtype=torch.long, device=herders.device)
        elif self.random is not None:
            selected = self.random(herders, targets)
        else:
            due = self.schedule.due(b, n, herders.device)
            selected = self.schedule.update_lazily(due, lambda: self.p2p.select(herders, targets))
        chased, velocity = self.chase(targets, selected), None
        if self.policy.reads_velocity:  # the chased target's (a herder with none: the herd's mean)
            velocity = self.chase(_target_velocities(td), selected)
        return self.policy(herders, chased, self.scenario.goal_radius, velocity), selected


class HierarchicalController(ScheduledController):
    """A learned selection policy over a learned driving policy (the paper's two-level scheme).

    Every ``decision_steps`` physics steps each herder picks, from its own observation only, the
    index of the target it pursues; in between the choice is held. The driver then turns (own
    position, chosen target) into a velocity for all herders of all environments in one call,
    the same :func:`~shepherd.tasks.drive_selected` the selection task trains with.
    ``decision_steps = 1`` queries the selector at every step, as the paper's validation does.

    Under topological sensing (``sensed_targets`` = the selector's M, ``level=scaling``) the env's
    ``("herders", "target_index")`` maps the choice among the sensed targets to the global target.

    ``lookahead`` (s) > 0: once the herd has been gathered, the selector sees every target shifted
    by that many seconds of its velocity (:mod:`shepherd.controllers.lookahead`); it then reads
    observations built from those positions instead of the env's. Not with topological sensing.
    """

    def __init__(self, scenario: ScenarioParams, selector: SelectionPolicy, driver: DrivingPolicy,
                 decision_steps: int = 1, name: str = "hierarchy", sensed_targets: int | None = None,
                 driver_goal_radius: float | None = None, separation: float = 0.0, lookahead: float = 0.0):
        if sensed_targets is not None and lookahead:
            raise ValueError(f"lookahead={lookahead} shifts the targets the selector reads, and under topological "
                             f"sensing it reads the env's view of them: use a set-based selector (controller=mappo)")
        if sensed_targets is not None:
            if selector.n_herders != 2 or selector.n_targets != sensed_targets:
                raise ValueError(f"topological sensing of the nearest herder and {sensed_targets} targets needs a "
                                 f"selection policy trained for N=2, M={sensed_targets}; this one was trained for "
                                 f"N={selector.n_herders}, M={selector.n_targets}")
        elif (selector.n_herders, selector.n_targets) != (scenario.n_herders, scenario.n_targets):
            raise ValueError(f"the selection policy was trained for N={selector.n_herders}, M={selector.n_targets}; "
                             f"this scenario has N={scenario.n_herders}, M={scenario.n_targets}")
        self._hold(scenario, selector, driver, decision_steps, name, driver_goal_radius, separation, lookahead)

    def _hold(self, scenario: ScenarioParams, selector: SelectionPolicy, driver: DrivingPolicy, decision_steps: int,
              name: str, driver_goal_radius: float | None, separation: float, lookahead: float) -> None:
        self.scenario, self.selector, self.driver, self.name = scenario, selector.eval(), driver.eval(), name
        self.schedule = DecisionSchedule(decision_steps)
        # the goal radius a goal-aware driver is told (m): rho_G, or what moves its aim (controllers/aim.py)
        self.driver_goal_radius = float(scenario.goal_radius if driver_goal_radius is None else driver_goal_radius)
        # m; > 0: no herder closes in on another nearer than this (tasks/separation.py)
        self.separation = check_separation(separation, "herder_separation")
        # a selector trained with commitment holds each target until it is inside, as in training
        self.commitment = Commitment(scenario.goal_radius) if selector.commit else None
        # s; > 0: once gathered, the selector sees the targets shifted by this much of their velocity
        # Lookahead refuses a value out of range (a ValueError naming the key)
        self.lookahead = Lookahead(lookahead, scenario.physics.dt, scenario.goal_radius) if lookahead else None
        self._perm: Tensor | None = None

    def per_env_states(self) -> tuple:
        return (self.commitment, self.lookahead)

    def _decide(self, herders: Tensor, targets: Tensor, td: TensorDictBase, due: Tensor | None = None,
                seen: Tensor | None = None) -> Tensor:
        """Choices from the targets as the selector ``seen`` them (default: where they are); a
        commitment holds on to targets by where they are."""
        choice = self.choose(herders, targets if seen is None else seen, td)
        return choice if self.commitment is None else self.commitment.choose(choice, targets, due)

    def _observations(self, herders: Tensor, targets: Tensor) -> Tensor:
        """Every herder's ``[H_j, H_others, T_1..T_M]`` (the selection env's layout) from goal-centred positions."""
        n = herders.shape[-2]
        if self._perm is None or self._perm.shape[0] != n or self._perm.device != herders.device:
            self._perm = observation_permutation(n, herders.device)
        return herder_observations(herders, targets, self._perm)

    def choose(self, herders: Tensor, targets: Tensor, td: TensorDictBase) -> Tensor:
        """Every herder's target, global indices ``[B, N]``, from the env's observation (with a
        lookahead: from one built of ``targets``, which are then the shifted ones)."""
        if self.lookahead is not None:
            return self._select(self._observations(herders, targets), td)
        choice = self._select(td.get(("herders", "observation")), td)
        sensed = td.get(("herders", "target_index"), None)
        if sensed is not None:  # topological sensing: slot among the sensed targets -> global index
            choice = sensed.gather(-1, choice.unsqueeze(-1)).squeeze(-1)
        return choice

    def _select(self, obs: Tensor, td: TensorDictBase) -> Tensor:
        """The selector's choices for ``obs``; a set selector trained with velocities also reads the
        env's ``target_vel [B, M, 2]`` (m/s)."""
        if getattr(self.selector.net, "velocities", False):
            velocities = td.get("target_vel")
            if velocities is None:  # at rest would be a silent, wrong input
                raise ValueError("this selector reads the targets' velocities (its arch has velocities=true), and "
                                 "the state it was given has no target_vel: allowed a caller that passes the env's "
                                 "raw state (evaluate.py, train.py, the TorchRL env)")
            return self.selector(obs, velocities=velocities)
        return self.selector(obs)

    @torch.no_grad()
    def act(self, herders: Tensor, targets: Tensor, center: Tensor, td: TensorDictBase) -> tuple[Tensor, Tensor]:
        b, n, _ = herders.shape
        _follow(self.selector, herders.device)
        _follow(self.driver, herders.device)
        due = self.schedule.due(b, n, herders.device)
        # every step, so that the velocity is one step's (the selector may not run at this one)
        seen = None if self.lookahead is None else self.lookahead(targets)
        # with decision_interval > 0 the selector runs only when some environment decides
        selected = self.schedule.update_lazily(due, lambda: self._decide(herders, targets, td, due, seen))
        velocities = _target_velocities(td) if self.driver.reads_velocity else None
        u = drive_selected(self.driver, herders, targets, selected, self.driver_goal_radius, velocities)
        return separate(herders, u, self.separation, self.scenario.physics.v_h), selected


class SetHierarchicalController(HierarchicalController):
    """A size-agnostic selector (:class:`~shepherd.models.set_selection.SetSelectionPolicy`) over its driver.

    It runs at any N, M with the weights it was trained with: every decision it builds herder j's
    full observation ``[H_j, H_others, T_1..T_M]`` from the goal-centred positions (the layout
    the selection env trains on) and the selector applies its own sensing (all, k nearest,
    radius), returning global target indices. The env's observation is not read, so under
    ``level=scaling`` the env's topological 2 x 5 view (and its ``target_index``) is ignored.
    """

    def __init__(self, scenario: ScenarioParams, selector: SelectionPolicy, driver: DrivingPolicy,
                 decision_steps: int = 1, name: str = "hierarchy", driver_goal_radius: float | None = None,
                 separation: float = 0.0, lookahead: float = 0.0):
        if not getattr(selector.net, "size_agnostic", False):
            raise ValueError("SetHierarchicalController needs a size-agnostic (set-based) selection policy")
        self._hold(scenario, selector, driver, decision_steps, name, driver_goal_radius, separation, lookahead)
        # its entity features measure distances from this scenario's goal edge, whatever it trained at
        selector.net.goal_radius = float(scenario.goal_radius)

    def choose(self, herders: Tensor, targets: Tensor, td: TensorDictBase) -> Tensor:
        """Every herder's target, global indices ``[B, N]``, from the full observations it builds."""
        return self._select(self._observations(herders, targets), td)
