"""What a run records about itself so it can be reproduced: full config, seed, git commit, versions."""

from __future__ import annotations

import math
import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

REPO = Path(__file__).resolve().parents[2]


def git_commit() -> str | None:
    """The repository's HEAD commit, with ``-dirty`` if tracked files changed; None outside git."""
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def json_safe(value: Any) -> Any:
    """Replace non-finite floats (``inf`` is a valid config value) by strings JSON accepts."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def json_restore(value: Any) -> Any:
    """Inverse of :func:`json_safe`: the strings ``"inf"``, ``"-inf"``, ``"nan"`` back to floats."""
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    if isinstance(value, dict):
        return {k: json_restore(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_restore(v) for v in value]
    return value


def command_line() -> str:
    """``sys.argv`` as typed, with the script path relative to the repository (``python -m`` puts
    an absolute path in ``argv[0]``), so that records carry no machine-specific paths."""
    from pathlib import Path

    argv = list(sys.argv)
    if argv:
        root = Path(__file__).resolve().parents[2]
        try:
            argv[0] = str(Path(argv[0]).resolve().relative_to(root))
        except ValueError:
            pass
    return " ".join(argv)


def run_info(cfg: DictConfig) -> dict[str, Any]:
    from importlib.metadata import version  # the installed versions, without importing TorchRL (seconds)

    import torch

    return {
        "config": json_safe(OmegaConf.to_container(cfg, resolve=True)),
        "seed": int(cfg.seed) if "seed" in cfg else None,
        "git_commit": git_commit(),
        "command": command_line(),
        "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "versions": {"python": platform.python_version(), "torch": torch.__version__,
                     "torchrl": version("torchrl"), "tensordict": version("tensordict")},
    }
