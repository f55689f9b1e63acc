"""Shared test settings and helpers.

Settings: headless plotting, no network logging, one torch thread (the tests' tensors are small;
intra-op threading on a shared 2-core machine only adds overhead).

Helpers are fixtures, so test modules never import each other:

- ``compose(name, overrides)``: ``conf/<name>.yaml`` composed as ``train.py``/``evaluate.py`` do;
- ``train_cfg(algo, *extra)``: a tiny ``train.py`` config for ``algo`` (a few iterations);
- ``run_script(*argv)``: a repository script or ``-m module`` in a subprocess, from the repo root;
- ``read_json`` (strict: NaN/Infinity rejected) and ``read_csv`` (rows as dicts);
- ``shipped_driver(name)``: a shipped driving policy, loaded once per session;
- ``shipped_copy``: a copy of shepherd/pretrained that the write guard protects for the test
  (``policy_io.PRETRAINED`` points at it), so a broken guard overwrites the copy, never a shipped
  file; ``shipped_probe``: a new path inside that copy that a guarded write must refuse, and
  ``pretrained_listing()`` of the protected directory.

Tiers: ``@pytest.mark.slow`` marks subprocess runs, sweeps, cluster launchers, crash tests,
training runs and long rollouts. ``python -m pytest tests`` leaves them out (pyproject's addopts);
``python -m pytest tests -m "slow or not slow"`` runs everything.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable, Sequence

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("WANDB_MODE", "disabled")

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)

# Under pytest-xdist each worker process owns an equal share of the cores: an evaluation with
# workers=null forks one process per core of that share (on 2 cores and 2 workers: none), instead
# of every worker forking one per core of the machine beside execnet's I/O thread.
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
if _WORKER.startswith("gw") and hasattr(os, "sched_setaffinity"):
    _cores = sorted(os.sched_getaffinity(0))
    _count, _index = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")), int(_WORKER[2:])
    os.sched_setaffinity(0, _cores[_index::_count] or [_cores[_index % len(_cores)]])

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"


# --------------------------------------------------------------------------- Hydra configs
def _compose(name: str, overrides: Sequence[str] = ()):
    import hydra
    from hydra.core.global_hydra import GlobalHydra

    from shepherd.experiment.hydra_setup import register_configs

    register_configs()
    GlobalHydra.instance().clear()
    with hydra.initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra.compose(name, overrides=list(overrides))


@pytest.fixture(scope="session")
def compose() -> Callable:
    """``compose(name, overrides) -> DictConfig``: ``conf/<name>.yaml`` with ``overrides``."""
    return _compose


# A few iterations of each algorithm and preset: validation on a handful of short episodes.
TINY = {
    "driving": ["progress=false", "validation.episodes=4", "validation.final_episodes=4", "validation.every_frames=1",
                "level.horizon=3", "eval_env.physics.dt=0.05", "checkpoint_every_s=0"],
    "selection": ["level=selection", "progress=false", "validation.episodes=3", "validation.final_episodes=3",
                  "validation.every_frames=1", "level.horizon=2", "level.containment_time=0.5",
                  "eval_env.physics.dt=0.05", "checkpoint_every_s=0", "algo.warm_start_episodes=4",
                  "algo.warm_start_steps=5"],
}
SMALL = {
    "ppo": ["algo.num_envs=16", "algo.rollout_steps=8", "algo.total_frames=256", "algo.minibatch_size=64"],
    "ppo_paper": ["algo.num_envs=8", "algo.rollout_steps=16", "algo.total_frames=128"],
    "dqn": ["algo.num_envs=16", "algo.rollout_steps=4", "algo.total_frames=256", "algo.warmup_frames=64",
            "algo.minibatch_size=32", "algo.updates_per_batch=2"],
    "dqn_paper": ["algo.total_frames=64", "algo.warmup_frames=16"],
    "mappo": ["algo.num_envs=8", "algo.rollout_steps=4", "algo.total_frames=64", "algo.minibatch_size=16",
              "algo.critic_warmup_iterations=1"],
    "mappo_paper": ["algo.num_envs=4", "algo.rollout_steps=4", "algo.total_frames=32", "algo.minibatch_size=16"],
    "dqn_ps": ["algo.num_envs=8", "algo.rollout_steps=4", "algo.total_frames=64", "algo.warmup_frames=16",
               "algo.minibatch_size=16", "algo.updates_per_batch=2"],
    "dqn_ps_paper": ["algo.total_frames=24", "algo.warmup_frames=8"],
}
SELECTION_ALGOS = ("mappo", "mappo_paper", "dqn_ps", "dqn_ps_paper")


@pytest.fixture(scope="session")
def train_cfg(compose) -> Callable:
    """``train_cfg(algo, *extra) -> DictConfig``: a tiny ``train.py`` run of ``algo`` at its level."""
    def make(algo: str, *extra: str):
        level = "selection" if algo in SELECTION_ALGOS else "driving"
        return compose("train", [f"algo={algo}", *TINY[level], *SMALL.get(algo, []), *extra])

    return make


# --------------------------------------------------------------------------- subprocesses and files
@pytest.fixture(scope="session")
def repo_root() -> Path:
    return ROOT


@pytest.fixture
def cli(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> Callable[..., tuple[int, str]]:
    """``cli(script, *args) -> (exit status, stderr)``: ``train.py`` or ``evaluate.py``'s ``__main__`` run
    in this process (``runpy``), so Hydra's parsing, ``run_job`` and the job run as from a shell."""
    import runpy

    from hydra._internal.hydra import Hydra

    # A launch composes the config twice: once only to read hydra.mode, which no config here sets
    # (None: the launch then appends hydra.mode=RUN, as it does when that lookup fails), and once to
    # run. These single runs skip the lookup: the same run, one compose (0.2 s) fewer.
    monkeypatch.setattr(Hydra, "get_mode", lambda self, config_name, overrides: None)

    def run(script: str, *args: str) -> tuple[int, str]:
        monkeypatch.setattr(sys, "argv", [str(ROOT / script), *args])
        capsys.readouterr()
        code = 0
        try:
            runpy.run_path(str(ROOT / script), run_name="__main__")
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 1
        return code, capsys.readouterr().err

    return run


@pytest.fixture(scope="session")
def run_script() -> Callable[..., subprocess.CompletedProcess]:
    """``run_script(*argv, timeout=300)``: ``python *argv`` from the repository root, headless, offline."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    env.setdefault("WANDB_MODE", "disabled")

    def run(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, *map(str, argv)], cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=timeout)

    return run


def _reject_constant(name: str):
    raise ValueError(f"non-finite number {name} in JSON")


@pytest.fixture(scope="session")
def read_json() -> Callable:
    """Strict JSON: NaN / Infinity are rejected."""
    return lambda path: json.loads(Path(path).read_text(), parse_constant=_reject_constant)


@pytest.fixture(scope="session")
def read_csv() -> Callable[[Path], list[dict[str, str]]]:
    def read(path: Path) -> list[dict[str, str]]:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))

    return read


# --------------------------------------------------------------------------- shipped policies
@pytest.fixture(scope="session")
def shipped_driver() -> Callable:
    """``shipped_driver(name="driving_ppo")``: the shipped driving policy ``name`` (loaded once; do not train it)."""
    from shepherd.policy_io import load_driving_policy, shipped_policy_path

    cache: dict = {}

    def load(name: str = "driving_ppo"):
        if name not in cache:
            cache[name] = load_driving_policy(shipped_policy_path(name))
        return cache[name]

    return load


def _pretrained_listing() -> dict[str, int]:
    from shepherd.policy_io import PRETRAINED

    return {p.name: p.stat().st_mtime_ns for p in PRETRAINED.iterdir()}


@pytest.fixture(scope="session")
def pretrained_listing() -> Callable[[], dict[str, int]]:
    """``pretrained_listing()``: name -> modification time of everything in shepherd/pretrained."""
    return _pretrained_listing


@pytest.fixture
def shipped_copy(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``<tmp>/shepherd/pretrained``: a copy of the shipped policies that the write guard protects
    for this test instead of the real directory (``policy_io.PRETRAINED`` points at it)."""
    from shepherd import policy_io

    copy = tmp_path_factory.mktemp("guarded") / "shepherd" / "pretrained"
    shutil.copytree(policy_io.PRETRAINED, copy)
    monkeypatch.setattr(policy_io, "PRETRAINED", copy)
    return copy


@pytest.fixture
def shipped_probe(shipped_copy: Path) -> Path:
    """A new ``.pt`` path inside the protected copy of shepherd/pretrained that a guarded write must refuse."""
    return shipped_copy / "test_probe.pt"
