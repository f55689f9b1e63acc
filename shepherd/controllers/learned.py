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
from shepherd.physics.simulator import ScenarioParams

PRETRAINED = Path(__file__).resolve().parents[1] / "pretrained"
FORMAT = "shepherd.driving.v1"


def save_driving_policy(policy: DrivingPolicy, arch: dict[str, Any], path: str | Path) -> Path:
    """Write a deployment policy; ``arch`` holds what :func:`load_driving_policy` needs to rebuild it."""
    from shepherd.experiment.checkpoint import save_atomic

    state = {k: v.detach().cpu().clone() for k, v in policy.net.state_dict().items()}
    return save_atomic({"format": FORMAT, "kind": policy.kind, "arch": dict(arch), "state_dict": state}, path)


def load_driving_policy(path: str | Path) -> DrivingPolicy:
    """Rebuild a :class:`DrivingPolicy` from a file written by :func:`save_driving_policy`."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint={str(path)!r} does not exist")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"checkpoint={str(path)!r} is not a shepherd driving policy (expected format {FORMAT})")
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
