"""Trained policies as controllers, and loading/saving of shipped driving policies.

A policy file (``.pt``) holds ``{"format", "kind", "arch", "state_dict"}`` with plain types only,
so it loads with ``torch.load(..., weights_only=True)``; a JSON file beside it records the command,
commit and validation metrics for humans.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import Tensor

from shepherd.controllers.base import Controller
from shepherd.controllers.heuristics import P2PController, P2PParams, _PeriodicSelection
from shepherd.models.driving import DrivingFeatures, DrivingPolicy, GaussianDrivingActor, QDrivingNet
from shepherd.models.selection import SelectionPolicy, make_selection_net
from shepherd.physics.simulator import ScenarioParams

PRETRAINED = Path(__file__).resolve().parents[1] / "pretrained"
FORMAT = "shepherd.driving.v1"


def driving_blob(policy: DrivingPolicy, arch: dict[str, Any]) -> dict[str, Any]:
    """A driving policy as plain types (what a ``.pt`` file holds)."""
    state = {k: v.detach().cpu().clone() for k, v in policy.net.state_dict().items()}
    return {"format": FORMAT, "kind": policy.kind, "arch": dict(arch), "state_dict": state}


def save_driving_policy(policy: DrivingPolicy, arch: dict[str, Any], path: str | Path) -> Path:
    """Write a deployment policy; ``arch`` holds what :func:`load_driving_policy` needs to rebuild it."""
    from shepherd.experiment.checkpoint import save_atomic

    return save_atomic(driving_blob(policy, arch), path)


def _read(path: str | Path, fmt: str, what: str) -> dict[str, Any]:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint={str(path)!r} does not exist")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("format") != fmt:
        raise ValueError(f"checkpoint={str(path)!r} is not a shepherd {what} (expected format {fmt})")
    return blob


def load_driving_policy(path: str | Path) -> DrivingPolicy:
    """Rebuild a :class:`DrivingPolicy` from a file written by :func:`save_driving_policy`."""
    return driving_from_blob(_read(path, FORMAT, "driving policy"))


def driving_from_blob(blob: dict[str, Any]) -> DrivingPolicy:
    """Inverse of :func:`driving_blob`."""
    a = blob["arch"]
    features = DrivingFeatures(a["features"], a["feature_scale"])
    if blob["kind"] == "ppo":
        net = GaussianDrivingActor(a["hidden"], a["v_h"], features)
    else:
        net = QDrivingNet(a["hidden"], a["v_h"], features, a.get("bins", 5))
    net.load_state_dict(blob["state_dict"])
    return DrivingPolicy(blob["kind"], net.eval())


def shipped_policy_path(name: str) -> Path:
    return PRETRAINED / f"{name}.pt"


class DrivingController(Controller):
    """A trained driver for every herder. With one target it drives it; with several, each
    herder's target comes from P2P selection (Auletta et al.), re-decided every 0.3 s."""

    def __init__(self, scenario: ScenarioParams, policy: DrivingPolicy, name: str = "driver"):
        self.s, self.policy, self.name = scenario, policy, name
        self.p2p = P2PController(scenario, P2PParams())
        self.selection: _PeriodicSelection = self.p2p.selection

    def reset(self, mask: Tensor | None = None) -> None:
        self.selection.reset(mask)

    @torch.no_grad()
    def act(self, herders: Tensor, targets: Tensor, center: Tensor, td: TensorDictBase) -> tuple[Tensor, Tensor]:
        b, n, _ = herders.shape
        if next(self.policy.parameters()).device != herders.device:
            self.policy.to(herders.device)
        if self.s.n_targets == 1:
            selected = torch.zeros(b, n, dtype=torch.long, device=herders.device)
        else:
            due = self.selection.due(b, n, herders.device)
            selected = self.selection.update(due, self.p2p.select(herders, targets))
        chosen = targets.gather(1, selected.clamp_min(0).unsqueeze(-1).expand(b, n, 2))
        com = targets.mean(dim=-2, keepdim=True).expand(b, n, 2)
        chosen = torch.where((selected >= 0).unsqueeze(-1), chosen, com)
        return self.policy(herders, chosen), selected


# ---------------------------------------------------------------------------- the hierarchy
SELECTION_FORMAT = "shepherd.selection.v1"


def save_hierarchy(selector: SelectionPolicy, arch: dict[str, Any], driver_blob: dict[str, Any],
                   path: str | Path) -> Path:
    """Write a selection policy together with the frozen driver it was trained over, so that one
    file is the whole hierarchical controller. ``arch``: ``n_herders, n_targets, hidden, scale``."""
    from shepherd.experiment.checkpoint import save_atomic

    state = {k: v.detach().cpu().clone() for k, v in selector.net.state_dict().items()}
    return save_atomic({"format": SELECTION_FORMAT, "kind": selector.kind, "arch": dict(arch), "state_dict": state,
                        "driver": driver_blob}, path)


def load_hierarchy(path: str | Path) -> tuple[SelectionPolicy, DrivingPolicy]:
    """Rebuild ``(selection policy, driving policy)`` from a file written by :func:`save_hierarchy`."""
    blob = _read(path, SELECTION_FORMAT, "selection policy")
    a = blob["arch"]
    net = make_selection_net(blob["kind"], a["n_herders"], a["n_targets"], a["hidden"], a["scale"],
                             a.get("features", "raw"))
    net.load_state_dict(blob["state_dict"])
    return SelectionPolicy(blob["kind"], net.eval()), driving_from_blob(blob["driver"])


class HierarchicalController(Controller):
    """A learned selection policy over a learned driving policy (the paper's two-level scheme).

    Every ``decision_steps`` physics steps each herder picks, from its own observation only, the
    index of the target it pursues; in between the choice is held. The driver then turns (own
    position, chosen target) into a velocity for all herders of all environments in one call.
    ``decision_steps = 1`` queries the selector at every step, as the paper's validation does.
    """

    def __init__(self, scenario: ScenarioParams, selector: SelectionPolicy, driver: DrivingPolicy,
                 decision_steps: int = 1, name: str = "hierarchy"):
        if (selector.n_herders, selector.n_targets) != (scenario.n_herders, scenario.n_targets):
            raise ValueError(f"the selection policy was trained for N={selector.n_herders}, M={selector.n_targets}; "
                             f"this scenario has N={scenario.n_herders}, M={scenario.n_targets}")
        self.s, self.selector, self.driver, self.name = scenario, selector.eval(), driver.eval(), name
        self.selection = _PeriodicSelection(decision_steps)

    def reset(self, mask: Tensor | None = None) -> None:
        self.selection.reset(mask)

    @torch.no_grad()
    def act(self, herders: Tensor, targets: Tensor, center: Tensor, td: TensorDictBase) -> tuple[Tensor, Tensor]:
        b, n, _ = herders.shape
        if next(self.selector.parameters()).device != herders.device:
            self.selector.to(herders.device)
            self.driver.to(herders.device)
        due = self.selection.due(b, n, herders.device)
        selected = self.selection.update(due, self.selector(td.get(("herders", "observation"))))
        chosen = targets.gather(1, selected.unsqueeze(-1).expand(b, n, 2))
        return self.driver(herders, chosen), selected
