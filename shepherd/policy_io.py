"""Policy files and the project's one atomic file writer.

A policy file (``.pt``) holds plain types only, so it loads with ``torch.load(...,
weights_only=True)``:

- ``shepherd.driving.v1``: ``{"format", "kind", "arch", "state_dict"}``, a driver ``(H, T) -> u``;
  ``kind`` is the algorithm family whose network it is (``ppo``: Gaussian mean, ``dqn``: grid Q-net).
- ``shepherd.selection.v1``: the same keys for the selector (``kind`` ``mappo`` or ``dqn``) plus
  ``"driver"``, the driving blob it was trained over, so one file is a whole hierarchy.

A JSON file beside each ``.pt`` records the command, commit and validation metrics for humans.
Shipped policies live in ``shepherd/pretrained``; :func:`resolve_policy` turns "a shipped name
or a path" into a path, and nothing is written there unless the caller says
``overwrite_shipped=True``.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import torch

from shepherd.models.driving import DrivingFeatures, DrivingPolicy, GaussianDrivingActor, QDrivingNet
from shepherd.models.selection import SelectionPolicy, make_selection_net

PRETRAINED = Path(__file__).resolve().parent / "pretrained"
DRIVING_FORMAT = "shepherd.driving.v1"
SELECTION_FORMAT = "shepherd.selection.v1"


class PolicyFileError(ValueError):
    """A policy file is missing, unreadable or of the wrong format; the message names the file."""


# ---------------------------------------------------------------------------- atomic writes
def write_atomic(path: str | Path, write: Callable[[io.BufferedWriter], None], *,
                 overwrite_shipped: bool = False) -> Path:
    """Write ``path`` through ``write(file)`` into a temp file in the same directory, then rename,
    so that a crash mid-write never leaves a truncated file where the last good one was."""
    path = Path(path)
    if not overwrite_shipped and _is_shipped(path):
        raise PermissionError(f"{path} is a shipped policy file in shepherd/pretrained: write elsewhere, "
                              f"or pass overwrite_shipped=True (--overwrite-shipped) to replace it on purpose")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


def save_torch(obj: Any, path: str | Path, *, overwrite_shipped: bool = False) -> Path:
    """``torch.save`` atomically."""
    return write_atomic(path, lambda f: torch.save(obj, f), overwrite_shipped=overwrite_shipped)


def write_json(path: str | Path, data: Any, *, overwrite_shipped: bool = False) -> Path:
    """JSON atomically, indented; NaN is refused, never written."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    return write_atomic(path, lambda f: f.write(text.encode()), overwrite_shipped=overwrite_shipped)


def write_text(path: str | Path, text: str) -> Path:
    return write_atomic(path, lambda f: f.write(text.encode()))


def load_torch(path: str | Path) -> Any:
    """``torch.load(weights_only=True)`` on CPU; a missing file is a ``FileNotFoundError`` naming it."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{str(path)!r} does not exist")
    return torch.load(path, map_location="cpu", weights_only=True)


def _is_shipped(path: Path) -> bool:
    try:
        path.resolve().relative_to(PRETRAINED)
    except ValueError:
        return False
    return path.suffix in (".pt", ".json")


# ---------------------------------------------------------------------------- names and paths
def shipped_policy_path(name: str) -> Path:
    return PRETRAINED / f"{name}.pt"


def shipped_names(prefix: str = "") -> list[str]:
    return sorted(p.stem for p in PRETRAINED.glob(f"{prefix}*.pt"))


def resolve_policy(name_or_path: str | Path, key: str = "checkpoint", prefix: str = "") -> Path:
    """A policy ``.pt`` from an existing path or a shipped name (``driving_ppo``, ``selection_mappo``...).

    ``key`` names the config entry in the error; ``prefix`` narrows the list of shipped names it offers.
    """
    path = Path(name_or_path)
    if path.exists():
        return path
    shipped = shipped_policy_path(str(name_or_path))
    if shipped.exists():
        return shipped
    raise FileNotFoundError(f"{key}={str(name_or_path)!r} is neither a file nor a shipped policy: allowed a path "
                            f"or one of {shipped_names(prefix)}")


# ---------------------------------------------------------------------------- driving policies
def driving_arch(hidden, features: str, v_h: float, feature_scale: float, bins: int = 5) -> dict[str, Any]:
    """What :func:`driving_from_blob` needs to rebuild a driver network (m, m/s)."""
    return {"hidden": list(hidden), "features": features, "v_h": float(v_h), "feature_scale": float(feature_scale),
            "bins": int(bins)}


def driving_blob(policy: DrivingPolicy, arch: dict[str, Any]) -> dict[str, Any]:
    """A driving policy as plain types (what a ``.pt`` file holds)."""
    state = {k: v.detach().cpu().clone() for k, v in policy.net.state_dict().items()}
    return {"format": DRIVING_FORMAT, "kind": policy.kind, "arch": dict(arch), "state_dict": state}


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


def save_driving_policy(policy: DrivingPolicy, arch: dict[str, Any], path: str | Path, *,
                        overwrite_shipped: bool = False) -> Path:
    """Write a deployment driver; ``arch`` holds what :func:`load_driving_policy` needs to rebuild it."""
    return save_torch(driving_blob(policy, arch), path, overwrite_shipped=overwrite_shipped)


def read_blob(path: str | Path, fmt: str) -> dict[str, Any]:
    """The plain-type content of a policy file of format ``fmt``."""
    blob = load_torch(path)
    if not isinstance(blob, dict) or blob.get("format") != fmt:
        found = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise PolicyFileError(f"checkpoint={str(path)!r} is not a shepherd {fmt} file (found {found!r})")
    return blob


def load_driving_policy(path: str | Path) -> DrivingPolicy:
    """Rebuild a :class:`DrivingPolicy` from a file written by :func:`save_driving_policy`."""
    return driving_from_blob(read_blob(path, DRIVING_FORMAT))


# ---------------------------------------------------------------------------- hierarchies
def selection_arch(net) -> dict[str, Any]:
    """What :func:`load_hierarchy` needs to rebuild a selection network (a ``SelectionActor`` or ``QSelectionNet``)."""
    return {"n_herders": net.n_herders, "n_targets": net.n_targets, "hidden": list(net.hidden), "scale": net.scale,
            "features": net.features.mode}


def save_hierarchy(selector: SelectionPolicy, arch: dict[str, Any], driver_blob: dict[str, Any],
                   path: str | Path, *, overwrite_shipped: bool = False) -> Path:
    """Write a selection policy together with the frozen driver it was trained over, so that one
    file is the whole hierarchical controller. ``arch``: ``n_herders, n_targets, hidden, scale, features``."""
    state = {k: v.detach().cpu().clone() for k, v in selector.net.state_dict().items()}
    blob = {"format": SELECTION_FORMAT, "kind": selector.kind, "arch": dict(arch), "state_dict": state,
            "driver": driver_blob}
    return save_torch(blob, path, overwrite_shipped=overwrite_shipped)


def load_hierarchy(path: str | Path) -> tuple[SelectionPolicy, DrivingPolicy]:
    """Rebuild ``(selection policy, driving policy)`` from a file written by :func:`save_hierarchy`."""
    blob = read_blob(path, SELECTION_FORMAT)
    a = blob["arch"]
    net = make_selection_net(blob["kind"], a["n_herders"], a["n_targets"], a["hidden"], a["scale"],
                             a.get("features", "raw"))
    net.load_state_dict(blob["state_dict"])
    return SelectionPolicy(blob["kind"], net.eval()), driving_from_blob(blob["driver"])


__all__ = ["PRETRAINED", "DRIVING_FORMAT", "SELECTION_FORMAT", "PolicyFileError", "write_atomic", "save_torch",
           "write_json", "write_text", "load_torch", "shipped_policy_path", "shipped_names", "resolve_policy",
           "driving_arch", "driving_blob", "driving_from_blob", "selection_arch", "save_driving_policy", "read_blob", "load_driving_policy",
           "save_hierarchy", "load_hierarchy"]
