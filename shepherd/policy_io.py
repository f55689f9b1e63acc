"""Policy files and the project's one atomic file writer.

A policy file (``.pt``) holds plain types only, so it loads with ``torch.load(...,
weights_only=True)``:

- ``shepherd.driving.v1``: ``{"format", "kind", "arch", "state_dict"}``, a driver ``(H, T) -> u``;
  ``kind`` is the algorithm family whose network it is (``ppo``: Gaussian mean, ``dqn``: grid Q-net).
- ``shepherd.selection.v1``: the same keys for the selector (``kind`` ``mappo`` or ``dqn``) plus
  ``"driver"``, the driving blob it was trained over, so one file is a whole hierarchy. Its
  ``arch.network`` is ``"mlp"`` (or absent: the fixed-size networks) or ``"set"`` (the
  size-agnostic :class:`~shepherd.models.set_selection.SetSelectionActor`, with its ``dim``,
  ``heads``, ``layers`` and sensing); such a file has ``arch.features = "set"``, so a reader
  older than it refuses it with a :class:`PolicyFileError` naming ``arch.features``.

A JSON file beside each ``.pt`` records the command, commit and validation metrics for humans.
Shipped policies live in ``shepherd/pretrained``; :func:`resolve_policy` turns "a shipped name
or a path" into a path, and nothing is written there unless the caller says
``overwrite_shipped=True``.

Bad files fail at load with a :class:`PolicyFileError` whose one-line message names the config
key the file came from (``controller.checkpoint``, ``algo.driver``, ``resume``...), the file and
what is allowed: a file that is not a torch file, one that carries code (refused by
``weights_only=True``), a format this version does not read, missing fields, an unknown
``kind``, an ``arch`` that does not fit the weights, non-finite weights. A failed write raises
:class:`WriteError` and leaves the previous file, if any, as it was; a write under
``shepherd/pretrained`` without ``overwrite_shipped=True`` raises :class:`ShippedWriteError`
before anything is written.
"""

from __future__ import annotations

import io
import json
import math
import os
import pickle
import tempfile
from pathlib import Path
from typing import Any, Callable

import torch

from shepherd.models.driving import FEATURES, DrivingFeatures, DrivingPolicy, GaussianDrivingActor, QDrivingNet
from shepherd.models.selection import SELECTION_FEATURES, SelectionPolicy, make_selection_net
from shepherd.models.set_selection import TARGET_KEYS, SetSelectionPolicy, make_set_actor

PRETRAINED = Path(__file__).resolve().parent / "pretrained"
DRIVING_FORMAT = "shepherd.driving.v1"
SELECTION_FORMAT = "shepherd.selection.v1"


FORMATS = {DRIVING_FORMAT: "a driving policy (train.py level=driving or herd_driving, or a shipped driving_* name)",
           SELECTION_FORMAT: "a hierarchy (train.py level=selection, or a shipped selection_* name)"}
DRIVING_KINDS, SELECTION_KINDS = ("ppo", "dqn"), ("mappo", "dqn")
# arch.network of a selection file: the fixed-size MLP (the default, also when the key is absent)
# or the size-agnostic set-based actor of models/set_selection.py
SELECTION_NETWORKS = ("mlp", "set")


class PolicyFileError(ValueError):
    """A policy or checkpoint file is unreadable, unsafe or not of the format asked for. The message
    is one line naming the config key, the file and what is allowed; ``train.py`` and
    ``evaluate.py`` print it as ``config error: ...`` with exit status 2."""


class WriteError(OSError):
    """:func:`write_atomic` could not write a file (disk full, read-only or missing directory...);
    the file that was there before, if any, is untouched and no temp file is left."""


class ShippedWriteError(PermissionError):
    """A write of a ``.pt`` or ``.json`` under ``shepherd/pretrained`` without ``overwrite_shipped=True``:
    refused before anything is written (:func:`refuse_shipped`)."""


class PolicyPath(type(Path())):
    """A path returned by :func:`resolve_policy` that remembers the config key it was given as, so
    that a loader called on it later (by a controller, an algorithm) names that key in its errors
    without every caller passing it along."""

    key: str | None = None


def _key(path: Path, key: str | None) -> str:
    return key or getattr(path, "key", None) or "checkpoint"


def _one_line(err: BaseException, limit: int = 160) -> str:
    """``Type: message`` of ``err`` on one line (torch's messages span many), cut to ``limit`` characters."""
    text = " ".join(line.strip() for line in str(err).splitlines() if line.strip())
    text = f"{type(err).__name__}: {text}" if text else type(err).__name__
    return text if len(text) <= limit else text[:limit - 3] + "..."


# ---------------------------------------------------------------------------- atomic writes
def write_atomic(path: str | Path, write: Callable[[io.BufferedWriter], None], *,
                 overwrite_shipped: bool = False) -> Path:
    """Write ``path`` through ``write(file)`` into a temp file in the same directory, then rename,
    so that a crash mid-write never leaves a truncated file where the last good one was."""
    path = Path(path)
    refuse_shipped(path, overwrite_shipped)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, path)
    except OSError as err:  # the OS refused (no space, read-only, not a directory): say which file, keep the one there
        failed = WriteError(f"could not write {str(path)!r} ({err.strerror or _one_line(err)}); "
                            f"the file that was there, if any, is unchanged")
        failed.errno = err.errno
        raise failed from err
    finally:
        if tmp is not None and os.path.exists(tmp):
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


# What torch.load raises on the bytes of a file that is not a whole torch file (found by loading
# truncated and corrupted copies of the shipped policies, text and random bytes). Only the
# torch.load call sits in the try: any of these there says "not a readable torch file".
_NOT_TORCH = (pickle.UnpicklingError, RuntimeError, OSError, EOFError, ValueError, KeyError, TypeError, IndexError,
              AttributeError)


def _unpickler_detail(message: str) -> str:
    """The line of a ``weights_only`` refusal that says what was refused, without torch's advice around it."""
    advice = ("Weights only load failed", "Please file an issue", "Check the documentation", "In PyTorch")
    lines = [ln.strip().removeprefix("WeightsUnpickler error:").strip() for ln in message.splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith(advice)]
    return " ".join(lines)[:160] or "refused"


def load_torch(path: str | Path, key: str | None = None) -> Any:
    """``torch.load(weights_only=True)`` on CPU. A missing file is a ``FileNotFoundError`` naming it;
    a directory, an unreadable file, one that is not a torch file or one that carries code (which
    ``weights_only=True`` refuses to run) is a :class:`PolicyFileError` naming ``key`` (default: the
    key a :class:`PolicyPath` remembers, else ``checkpoint``)."""
    key, path = _key(path, key), Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{key}={str(path)!r} does not exist")
    if not path.is_file():
        raise PolicyFileError(f"{key}={str(path)!r} is a directory: allowed a .pt file")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        detail = _unpickler_detail(str(err))
        if "GLOBAL" in detail:  # a class or function to import: the pickle would run code
            raise PolicyFileError(
                f"{key}={str(path)!r} holds objects other than tensors and plain types ({detail}), refused by "
                f"torch.load(weights_only=True) so that no code in a file runs: allowed a file written by "
                f"train.py, or by torch.save of tensors, numbers, strings, lists and dicts") from None
        raise PolicyFileError(f"{key}={str(path)!r} is not a torch file (UnpicklingError: {detail}): "
                              f"allowed a whole .pt file written by train.py or torch.save") from None
    except _NOT_TORCH as err:
        what = "cannot be read" if isinstance(err, PermissionError) else "is not a readable torch file"
        raise PolicyFileError(f"{key}={str(path)!r} {what} ({_one_line(err)}): "
                              f"allowed a whole .pt file written by train.py or torch.save") from None


def refuse_shipped(path: str | Path, overwrite_shipped: bool = False) -> None:
    """Raise :class:`ShippedWriteError` if ``path`` (however spelled) is a ``.pt`` or ``.json`` under
    ``shepherd/pretrained`` and ``overwrite_shipped`` is false. :func:`write_atomic` calls it before
    every write; a command calls it first so that it refuses before doing any work."""
    if not overwrite_shipped and _is_shipped(Path(path)):
        raise ShippedWriteError(f"{str(path)!r} is under shepherd/pretrained, which holds the shipped policies: "
                                f"allowed a path outside it, or overwrite_shipped=True (--overwrite-shipped) "
                                f"to replace a shipped file on purpose")


def in_pretrained(path: str | Path) -> bool:
    """Whether ``path`` (however spelled) is ``shepherd/pretrained`` or anything under it."""
    try:
        Path(path).resolve().relative_to(PRETRAINED)
    except ValueError:
        return False
    return True


def unwritable_reason(directory: Path) -> str | None:
    """Why ``directory`` could not be created and written, or None if it can. Creates nothing: the
    first existing ancestor must be a directory this process may write into."""
    path = Path(directory).absolute()
    for parent in (path, *path.parents):
        if parent.exists():
            if not parent.is_dir():
                return f"{str(parent)!r} is a file, not a directory"
            if not os.access(parent, os.W_OK | os.X_OK):
                return f"{str(parent)!r} is not writable"
            return None
    return "no existing ancestor"


def _is_shipped(path: Path) -> bool:
    return in_pretrained(path) and path.suffix in (".pt", ".json")


# ---------------------------------------------------------------------------- names and paths
def shipped_policy_path(name: str) -> Path:
    return PRETRAINED / f"{name}.pt"


def shipped_names(prefix: str = "") -> list[str]:
    return sorted(p.stem for p in PRETRAINED.glob(f"{prefix}*.pt"))


def resolve_policy(name_or_path: str | Path, key: str = "checkpoint", prefix: str = "") -> PolicyPath:
    """A policy ``.pt`` from an existing path or a shipped name (``driving_ppo``, ``selection_mappo``...).

    ``key`` names the config entry in the errors, here and in the loaders later called on the
    returned :class:`PolicyPath`; ``prefix`` narrows the list of shipped names it offers. The file
    must be a readable torch file, and one that says it is a shepherd policy must be a whole one
    (:func:`check_policy_blob`), so a corrupt file fails here, at the key that named it; whether it
    is of the format the caller wants is the loader's check.
    """
    path = Path(name_or_path)
    if not path.exists():
        path = shipped_policy_path(str(name_or_path))
        if not path.exists():
            raise FileNotFoundError(f"{key}={str(name_or_path)!r} is neither a file nor a shipped policy: allowed "
                                    f"a path or one of {shipped_names(prefix)}")
    out = PolicyPath(path)
    out.key = key
    blob = load_torch(out)
    if isinstance(blob, dict) and str(blob.get("format", "")).startswith("shepherd."):
        check_policy_blob(blob, f"{key}={str(path)!r}")
    return out


def check_policy_blob(blob: dict[str, Any], where: str) -> None:
    """Raise :class:`PolicyFileError` (``where`` leads the message, e.g. ``controller.checkpoint='x.pt'``)
    unless ``blob`` is a whole policy of a format this version reads; rebuilds its networks."""
    fmt = blob.get("format")
    if fmt == DRIVING_FORMAT:
        driving_from_blob(blob, where)
    elif fmt == SELECTION_FORMAT:
        selection_from_blob(blob, where)
    else:
        raise PolicyFileError(f"{where} has format {fmt!r}, which this version does not read: "
                              f"allowed {DRIVING_FORMAT!r} or {SELECTION_FORMAT!r}")


def _require(ok: bool, where: str, problem: str, allowed: str) -> None:
    if not ok:
        raise PolicyFileError(f"{where} {problem}: allowed {allowed}")


def _is_int(value: Any, low: int = 1) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= low


def _is_positive(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


def _check_fields(blob: Any, where: str, kinds: tuple[str, ...], extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """The fields every policy blob has, of the right types; returns its ``arch``."""
    _require(isinstance(blob, dict), where, f"holds a {type(blob).__name__}", "a dict written by train.py")
    fields = ("format", "kind", "arch", "state_dict", *extra)
    missing = [k for k in fields if k not in blob]
    _require(not missing, where, f"lacks the field(s) {missing}", f"a file with {list(fields)}")
    _require(blob["kind"] in kinds, where, f"has kind={blob['kind']!r}", f"one of {list(kinds)}")
    _require(isinstance(blob["arch"], dict), where, f"has arch={blob['arch']!r}", "a dict")
    state = blob["state_dict"]
    _require(isinstance(state, dict) and all(isinstance(v, torch.Tensor) for v in state.values()), where,
             "has a state_dict that is not a dict of tensors", "a network's state_dict")
    bad = next((k for k, v in state.items() if v.is_floating_point() and not torch.isfinite(v).all()), None)
    _require(bad is None, where, f"has non-finite (NaN or inf) weights in {bad!r}", "finite weights")
    return blob["arch"]


def _check_hidden(a: dict[str, Any], where: str) -> None:
    hidden = a.get("hidden")
    _require(isinstance(hidden, (list, tuple)) and len(hidden) > 0 and all(_is_int(h) for h in hidden), where,
             f"has arch.hidden={hidden!r}", "a non-empty list of layer widths >= 1")


def _load_weights(net: torch.nn.Module, state: dict[str, Any], where: str) -> None:
    """``net.load_state_dict(state)``; a state dict of another architecture is the file's fault, said so."""
    try:
        net.load_state_dict(state)
    except RuntimeError as err:  # missing or unexpected keys, size mismatches
        raise PolicyFileError(f"{where} has weights that do not fit its arch ({_one_line(err, 240)}): allowed "
                              f"a file written by train.py, whose arch and state_dict match") from None


# ---------------------------------------------------------------------------- driving policies
def driving_arch(hidden, features: str, v_h: float, feature_scale: float, bins: int = 5) -> dict[str, Any]:
    """What :func:`driving_from_blob` needs to rebuild a driver network (m, m/s)."""
    return {"hidden": list(hidden), "features": features, "v_h": float(v_h), "feature_scale": float(feature_scale),
            "bins": int(bins)}


def driving_blob(policy: DrivingPolicy, arch: dict[str, Any]) -> dict[str, Any]:
    """A driving policy as plain types (what a ``.pt`` file holds)."""
    state = {k: v.detach().cpu().clone() for k, v in policy.net.state_dict().items()}
    return {"format": DRIVING_FORMAT, "kind": policy.kind, "arch": dict(arch), "state_dict": state}


def driving_from_blob(blob: dict[str, Any], where: str = "driving policy") -> DrivingPolicy:
    """Inverse of :func:`driving_blob`; a blob that is not a whole driving policy is a
    :class:`PolicyFileError` led by ``where``."""
    a = _check_fields(blob, where, DRIVING_KINDS)
    _check_hidden(a, where)
    _require(a.get("features") in FEATURES, where, f"has arch.features={a.get('features')!r}",
             f"one of {list(FEATURES)}")
    for k in ("v_h", "feature_scale"):
        _require(_is_positive(a.get(k)), where, f"has arch.{k}={a.get(k)!r}", "a finite number > 0")
    _require(_is_int(a.get("bins", 5), 2), where, f"has arch.bins={a.get('bins')!r}", "an integer >= 2")
    features = DrivingFeatures(a["features"], a["feature_scale"])
    if blob["kind"] == "ppo":
        net = GaussianDrivingActor(a["hidden"], a["v_h"], features)
    else:
        net = QDrivingNet(a["hidden"], a["v_h"], features, a.get("bins", 5))
    _load_weights(net, blob["state_dict"], where)
    aim, radii = a.get("aim_fraction"), a.get("goal_radii_m")  # only in goal-aware distilled drivers
    _require(aim is None or (_is_positive(aim) and aim <= 1.0), where, f"has arch.aim_fraction={aim!r}",
             "a number in (0, 1]")
    _require(radii is None or (isinstance(radii, (list, tuple)) and len(radii) == 2 and all(map(_is_positive, radii))
                               and radii[0] <= radii[1]), where, f"has arch.goal_radii_m={radii!r}",
             "[smallest, largest] radius in m, > 0")
    return DrivingPolicy(blob["kind"], net.eval(), aim_fraction=None if aim is None else float(aim),
                         goal_radii=None if radii is None else (float(radii[0]), float(radii[1])))


def save_driving_policy(policy: DrivingPolicy, arch: dict[str, Any], path: str | Path, *,
                        overwrite_shipped: bool = False) -> Path:
    """Write a deployment driver; ``arch`` holds what :func:`load_driving_policy` needs to rebuild it."""
    return save_torch(driving_blob(policy, arch), path, overwrite_shipped=overwrite_shipped)


def read_blob(path: str | Path, fmt: str, key: str | None = None) -> dict[str, Any]:
    """The plain-type content of a policy file of format ``fmt``; errors name ``key`` (see :func:`load_torch`)."""
    key = _key(path, key)
    blob = load_torch(path, key)
    if not isinstance(blob, dict) or blob.get("format") != fmt:
        found = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise PolicyFileError(f"{key}={str(path)!r} is not a {fmt} file (found {found!r}): allowed {FORMATS[fmt]}")
    return blob


def load_driving_policy(path: str | Path, key: str | None = None) -> DrivingPolicy:
    """Rebuild a :class:`DrivingPolicy` from a file written by :func:`save_driving_policy`."""
    key = _key(path, key)
    return driving_from_blob(read_blob(path, DRIVING_FORMAT, key), f"{key}={str(path)!r}")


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


def selection_from_blob(blob: dict[str, Any], where: str = "hierarchy") -> tuple[SelectionPolicy, DrivingPolicy]:
    """``(selection policy, driving policy)`` from the content of a hierarchy file; a blob that is not
    a whole one is a :class:`PolicyFileError` led by ``where``."""
    a = _check_fields(blob, where, SELECTION_KINDS, extra=("driver",))
    _check_hidden(a, where)
    network = a.get("network", "mlp")  # absent: the fixed-size MLP
    _require(network in SELECTION_NETWORKS, where, f"has arch.network={network!r}",
             f"one of {list(SELECTION_NETWORKS)}")
    for k in ("n_herders", "n_targets"):
        _require(_is_int(a.get(k)), where, f"has arch.{k}={a.get(k)!r}", "an integer >= 1")
    _require(_is_positive(a.get("scale")), where, f"has arch.scale={a.get('scale')!r}", "a finite number > 0")
    selector = _set_selector(blob, a, where) if network == "set" else _mlp_selector(blob, a, where)
    commit = a.get("commit", False)  # absent from files without commitment: false
    _require(isinstance(commit, bool), where, f"has arch.commit={commit!r}", "true or false")
    selector.commit = commit
    driver = blob["driver"]
    _require(isinstance(driver, dict) and driver.get("format") == DRIVING_FORMAT, where,
             "has a driver that is not a driving policy", f"a {DRIVING_FORMAT} blob under 'driver'")
    return selector, driving_from_blob(driver, f"{where} (its driver)")


def _mlp_selector(blob: dict[str, Any], a: dict[str, Any], where: str) -> SelectionPolicy:
    """The fixed-size selector of a hierarchy file (``arch.network`` ``"mlp"`` or absent)."""
    features = a.get("features", "raw")
    _require(features in SELECTION_FEATURES, where, f"has arch.features={features!r}",
             f"one of {list(SELECTION_FEATURES)}")
    net = make_selection_net(blob["kind"], a["n_herders"], a["n_targets"], a["hidden"], a["scale"], features)
    _load_weights(net, blob["state_dict"], where)
    return SelectionPolicy(blob["kind"], net.eval())


def _set_selector(blob: dict[str, Any], a: dict[str, Any], where: str) -> SelectionPolicy:
    """The size-agnostic selector of a hierarchy file (``arch.network = "set"``, a
    :class:`SetSelectionActor`, MAPPO only)."""
    _require(blob["kind"] == "mappo", where, f"has kind={blob['kind']!r} with arch.network='set'", "kind 'mappo'")
    for k in ("dim", "heads", "layers"):
        _require(_is_int(a.get(k)), where, f"has arch.{k}={a.get(k)!r}", "an integer >= 1")
    _require(a["dim"] % a["heads"] == 0, where, f"has arch.heads={a['heads']!r}", f"a divisor of arch.dim={a['dim']}")
    for k in ("sensed_targets", "sensed_herders"):
        _require(_is_int(a.get(k, 0), 0), where, f"has arch.{k}={a.get(k)!r}", "an integer >= 0 (0: all)")
    radius = a.get("sensing_radius", 0.0)
    _require(isinstance(radius, (int, float)) and not isinstance(radius, bool) and math.isfinite(radius)
             and radius >= 0, where, f"has arch.sensing_radius={radius!r}", "a finite number >= 0 (0: no limit)")
    keys = a.get("target_keys", "all")
    _require(keys in TARGET_KEYS, where, f"has arch.target_keys={keys!r}", f"one of {list(TARGET_KEYS)}")
    _require(isinstance(a.get("velocities", False), bool), where, f"has arch.velocities={a.get('velocities')!r}",
             "true or false")
    net = make_set_actor(a)
    _load_weights(net, blob["state_dict"], where)
    return SetSelectionPolicy(net.eval())


def load_hierarchy(path: str | Path, key: str | None = None) -> tuple[SelectionPolicy, DrivingPolicy]:
    """Rebuild ``(selection policy, driving policy)`` from a file written by :func:`save_hierarchy`."""
    key = _key(path, key)
    return selection_from_blob(read_blob(path, SELECTION_FORMAT, key), f"{key}={str(path)!r}")


__all__ = ["PRETRAINED", "DRIVING_FORMAT", "SELECTION_FORMAT", "FORMATS", "PolicyFileError", "WriteError",
           "ShippedWriteError", "PolicyPath", "in_pretrained", "refuse_shipped", "write_atomic", "save_torch",
           "write_json", "write_text", "load_torch", "shipped_policy_path", "shipped_names", "resolve_policy",
           "check_policy_blob", "driving_arch", "driving_blob", "driving_from_blob", "selection_arch",
           "save_driving_policy", "read_blob", "load_driving_policy", "save_hierarchy", "selection_from_blob",
           "load_hierarchy"]
