"""Bad inputs to ``train.py``, ``evaluate.py`` and every ``python -m`` entry point: each is one line
on stderr that names the key or argument, the value and what is allowed, with exit status 2 and
no traceback; Hydra's own messages for unknown groups and keys (exit status 1) are the only other
answer. Nothing may be left half-written: a write the OS refuses leaves the previous file and no
temp file, and a write into shepherd/pretrained is refused before anything is written.

Most cases run the real command line in this process (``runpy`` of the script, so Hydra's parsing
and error reporting, ``run_job`` and the job all run as they do from a shell); the four inputs of
the issue that ended in a traceback also run as subprocesses, end to end. docs/errors.md lists the
checked inputs.
"""

from __future__ import annotations

import errno
import os
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from shepherd.policy_io import (PolicyFileError, WriteError, load_driving_policy, load_torch, resolve_policy,
                                save_torch, shipped_policy_path, write_atomic, write_json)


# in-process runs: no log files, no .hydra directory, no handlers left on the root logger
QUIET = ["hydra/job_logging=disabled", "hydra/hydra_logging=disabled", "hydra.output_subdir=null"]
EVAL = ["episodes=2", "video=false", "plots=false", "progress=false", "baseline=null"]
# small enough that a case which wrongly passes validation still ends in seconds
TRAIN = ["progress=false", "checkpoint_every_s=0", "validation.episodes=2", "validation.final_episodes=2",
         "validation.every_frames=1", "level.horizon=3", "eval_env.physics.dt=0.05", "algo.num_envs=8",
         "algo.rollout_steps=4", "algo.total_frames=32", "algo.minibatch_size=16"]
SELECTION = ["level=selection", "algo=mappo", "level.containment_time=0.5", "level.horizon=2",
             "algo.warm_start_episodes=2", "algo.warm_start_steps=2", "algo.critic_warmup_iterations=0"]
# a device this machine lacks: plain cuda without CUDA, else one index past the last GPU
MISSING_DEVICE = "cuda" if not torch.cuda.is_available() else f"cuda:{torch.cuda.device_count()}"


@dataclass(frozen=True)
class Case:
    script: str  # evaluate.py or train.py
    args: tuple[str, ...]  # overrides; {name} is a file of the ``files`` fixture
    needles: tuple[str, ...]  # what the message must name: the key, the value
    code: int = 2  # 1: Hydra's own message (unknown group, key or type)
    allowed: str = "allowed"  # how the line says what is allowed (a controller's kind check: "not <kind>")
    subprocess: bool = False  # also run end to end in a fresh interpreter


def E(*args: str, needles: tuple[str, ...], **kw) -> Case:
    """An ``evaluate.py`` case; ``level=driving controller=p2p`` unless the case says otherwise."""
    extra = [] if any(a.startswith("level=") for a in args) else ["level=driving"]
    extra += [] if any(a.startswith("controller=") for a in args) else ["controller=p2p"]
    if any(a.startswith("controller@baseline=") for a in args):  # the case composes its own baseline
        base = [a for a in EVAL if a != "baseline=null"]
    else:
        base = EVAL
    return Case("evaluate.py", (*base, *extra, *args), needles, **kw)


def T(*args: str, needles: tuple[str, ...], selection: bool = False, **kw) -> Case:
    """A ``train.py`` case (a tiny ppo run at level=driving, or mappo at level=selection)."""
    return Case("train.py", (*TRAIN, *(SELECTION if selection else ()), *args), needles, **kw)


CASES: dict[str, Case] = {
    # ---- the four inputs of issue 12 that ended in a traceback
    "eval-device-missing": E(f"device={MISSING_DEVICE}", needles=("device", MISSING_DEVICE, "'cpu'"),
                             subprocess=True),
    "train-device-missing": T(f"device={MISSING_DEVICE}", needles=("device", MISSING_DEVICE, "'cpu'")),
    "eval-checkpoint-text": E("controller=ppo", "controller.checkpoint={text}",
                              needles=("controller.checkpoint", "text.pt", "not a readable torch file"),
                              subprocess=True),
    "train-resume-garbage": T("resume={garbage_run}", needles=("resume", "garbage_run", "torch file"), subprocess=True),
    # the driving env observes [H, T]: a velocity-aware driver trains only by APG, which sees V
    "train-ppo-velocity-features": T("algo.features=relative_velocity",
                                     needles=("algo.features", "relative_velocity", "'relative_goal'", "algo=apg")),
    # APG widens only a relative driver: a goal-aware one has no [T, T - H]-only first layer to widen
    "train-apg-velocity-from-goal-driver": T("level=herd_driving", "algo=apg", "algo.init_actor=driving_herd_goal",
                                             "algo.features=relative_velocity",
                                             needles=("algo.features", "algo.init_actor='driving_herd_goal'",
                                                      "'relative_goal'", "allowed a relative driver")),
    "eval-checkpoint-code": E("controller=ppo", "controller.checkpoint={evil}",
                              needles=("controller.checkpoint", "evil.pt", "weights_only=True"), subprocess=True),
    "train-resume-code": T("resume={evil_run}", needles=("resume", "evil_run", "weights_only=True")),
    "eval-selection-as-driver": E("controller=ppo", f"controller.checkpoint={shipped_policy_path('selection_mappo')}",
                                  needles=("controller.checkpoint", "selection_mappo.pt", "shepherd.driving.v1"),
                                  subprocess=True),
    # ---- Hydra's own messages (exit status 1): unknown groups, keys, types
    "hydra-unknown-level": Case("evaluate.py", ("level=nope",), ("level", "nope", "Available options in 'level'"),
                                code=1),
    "hydra-unknown-controller": Case("evaluate.py", ("controller=nope",),
                                     ("controller", "nope", "Available options in 'controller'"), code=1),
    "hydra-unknown-key": Case("evaluate.py", ("foo=1",), ("foo", "not in 'EvaluateConfig'"), code=1),
    "hydra-unknown-controller-key": Case("evaluate.py", ("controller=p2p", "controller.nope=1"),
                                         ("controller.nope", "not in 'P2PParamsConfig'"), code=1),
    "hydra-seed-not-int": Case("evaluate.py", ("seed=abc",), ("seed", "abc", "converted to Integer"), code=1),
    "hydra-unknown-algo": Case("train.py", ("algo=nope",), ("algo", "nope", "Available options in 'algo'"), code=1),
    # ---- policy files given to evaluate.py
    "eval-checkpoint-truncated": E("controller=ppo", "controller.checkpoint={truncated}",
                                   needles=("controller.checkpoint", "truncated.pt")),
    "eval-checkpoint-empty": E("controller=ppo", "controller.checkpoint={empty}",
                               needles=("controller.checkpoint", "empty.pt")),
    "eval-checkpoint-directory": E("controller=ppo", "controller.checkpoint={adir}",
                                   needles=("controller.checkpoint", "adir", "directory")),
    "eval-checkpoint-missing": E("controller=ppo", "controller.checkpoint=/nonexistent/x.pt",
                                 needles=("controller.checkpoint", "/nonexistent/x.pt", "driving_ppo")),
    "eval-checkpoint-wrong-shapes": E("controller=ppo", "controller.checkpoint={wrong_shapes}",
                                      needles=("controller.checkpoint", "wrong_shapes.pt", "size mismatch")),
    "eval-checkpoint-missing-weights": E("controller=ppo", "controller.checkpoint={missing_weights}",
                                         needles=("controller.checkpoint", "missing_weights.pt", "Missing key")),
    "eval-checkpoint-nan": E("controller=ppo", "controller.checkpoint={nan}",
                             needles=("controller.checkpoint", "nan.pt", "non-finite", "net.0.weight")),
    "eval-checkpoint-inf": E("controller=ppo", "controller.checkpoint={inf}",
                             needles=("controller.checkpoint", "inf.pt", "non-finite")),
    "eval-checkpoint-format-v2": E("controller=ppo", "controller.checkpoint={v2}",
                                   needles=("controller.checkpoint", "v2.pt", "shepherd.driving.v2")),
    "eval-checkpoint-no-arch": E("controller=ppo", "controller.checkpoint={no_arch}",
                                 needles=("controller.checkpoint", "no_arch.pt", "'arch'")),
    "eval-checkpoint-kind": E("controller=ppo", "controller.checkpoint={kind_sac}",
                              needles=("controller.checkpoint", "kind_sac.pt", "kind='sac'")),
    "eval-checkpoint-bad-arch": E("controller=ppo", "controller.checkpoint={bad_arch}",
                                  needles=("controller.checkpoint", "bad_arch.pt", "arch.features='spherical'")),
    "eval-checkpoint-list": E("controller=ppo", "controller.checkpoint={a_list}",
                              needles=("controller.checkpoint", "a_list.pt", "found 'list'")),
    "eval-checkpoint-other-kind": E("controller=dqn", "controller.checkpoint=driving_ppo",
                                    needles=("controller.checkpoint", "driving_ppo.pt", "ppo policy"),
                                    allowed="not dqn"),
    "eval-baseline-checkpoint-text": E("controller@baseline=ppo", "baseline.checkpoint={text}",
                                       needles=("baseline.checkpoint", "text.pt", "not a readable torch file")),
    "eval-driver-as-hierarchy": E("level=selection", "controller=mappo", "controller.checkpoint=driving_ppo",
                                  needles=("controller.checkpoint", "driving_ppo.pt", "shepherd.selection.v1")),
    "eval-hierarchy-bad-driver": E("level=selection", "controller=mappo", "controller.checkpoint={bad_driver}",
                                   needles=("controller.checkpoint", "bad_driver.pt", "its driver")),
    "eval-hierarchy-kind": E("level=selection", "controller=mappo", "controller.checkpoint={selection_kind}",
                             needles=("controller.checkpoint", "selection_kind.pt", "kind='ppo'")),
    # ---- evaluate.py's own keys and the scenario
    "eval-device-unknown": E("device=tpu", needles=("device", "tpu", "allowed one of ['cpu'")),
    "eval-episodes-zero": E("episodes=0", needles=("episodes", "0", ">= 1")),
    "eval-episodes-negative": E("episodes=-5", needles=("episodes", "-5", "an integer >= 1")),
    "eval-batch-size-zero": E("batch_size=0", needles=("batch_size", "0", "an integer >= 1 or null")),
    "eval-workers-zero": E("workers=0", needles=("workers", "0", "an integer >= 1 or null")),
    "eval-lookahead-too-long": E("level=selection", "controller=mappo", "controller.lookahead=5",
                                 needles=("controller.lookahead", "5", "0 to 2")),
    "eval-run-dir-under-a-file": E("hydra.run.dir={text}/run", needles=("hydra.run.dir", "text.pt", "is a file"),
                                   subprocess=True),
    "eval-seed-negative": E("seed=-1", needles=("seed", "-1", "[0, 4294967295]")),
    "eval-seed-huge": E("seed=99999999999999999999", needles=("seed", "99999999999999999999", "[0, 4294967295]")),
    "eval-herders-zero": E("level.n_herders=0", needles=("level.n_herders", "0", "an integer >= 1")),
    "eval-targets-zero": E("level.n_targets=0", needles=("level.n_targets", "0", "an integer >= 1")),
    "eval-horizon-zero": E("level.horizon=0", needles=("level.horizon", "0", "allowed > 0 (s)")),
    "eval-dt-zero": E("env.physics.dt=0", needles=("env.physics.dt", "0", "a finite value > 0 (s)")),
    "eval-dt-negative": E("env.physics.dt=-0.01", needles=("env.physics.dt", "-0.01", "a finite value > 0 (s)")),
    "eval-goal-radius-zero": E("env.goal.radius=0",
                               needles=("env.goal.radius", "0", "in (0, env.start_radius = 25.0)")),
    "eval-goal-radius-past-start": E("env.goal.radius=30", needles=("env.goal.radius", "30", "env.start_radius")),
    "eval-start-radius-negative": E("env.start_radius=-1", needles=("env.start_radius", "-1", "allowed > 0 (m)")),
    "eval-chi-star": E("level.chi_star=1.5", needles=("level.chi_star", "1.5", "in (0, 1]")),
    "eval-zeta-unstable": E("env.physics.zeta=1000", needles=("env.physics.zeta", "1000", "Euler", "< 2/dt = 200")),
    "eval-sensed-negative": E("level.sensed_targets=-1", needles=("level.sensed_targets", "-1", "an integer >= 0")),
    "eval-trajectory-unknown": E("env.goal.trajectory=spiral", needles=("env.goal.trajectory", "spiral", "static")),
    "eval-perturbation-floor": E("env.perturbation.floor=1.5", needles=("env.perturbation.floor", "1.5", "in (0, 1)")),
    "eval-level-name-unknown": E("level.name=nope", needles=("level.name", "nope", "driving")),
    "eval-compare-unknown": E("compare=[p2p,nope]", needles=("compare", "nope", "lama")),
    "eval-compare-twice": E("compare=[p2p,p2p]", needles=("compare", "p2p", "distinct controller names")),
    "eval-controller-name-unknown": E("controller=ppo", "controller.name=foo",
                                      needles=("controller.name", "foo", "p2p")),
    "eval-decision-interval": E("level=selection", "controller=mappo", "controller.decision_interval=-1",
                                needles=("controller.decision_interval", "-1", ">= 0")),
    # ---- train.py
    "train-resume-missing-dir": T("resume=/nonexistent/run", needles=("resume", "/nonexistent/run", "checkpoint.pt")),
    "train-resume-no-checkpoint": T("resume={empty_run}", needles=("resume", "empty_run", "checkpoint.pt")),
    "train-resume-truncated": T("resume={truncated_run}", needles=("resume", "truncated_run", "torch file")),
    "train-resume-no-config": T("resume={no_config_run}", needles=("resume", "no_config_run", "'config'")),
    "train-resume-other-algo": T("resume={foreign_run}", needles=("resume", "foreign_run", "algo.name='dqn'")),
    "train-resume-change-algo": T("resume={ppo_run}", "algo=dqn", needles=("algo", "dqn", "algo='ppo'")),
    "train-run-dir-under-a-file": T("hydra.run.dir={text}/run", needles=("hydra.run.dir", "text.pt", "is a file")),
    "train-init-actor-dqn": T("algo.init_actor=driving_dqn", needles=("algo.init_actor", "driving_dqn", "dqn policy")),
    "train-run-dir-in-pretrained": T("hydra.run.dir={shipped}/run",
                                     needles=("hydra.run.dir", "/run", "under shepherd/pretrained")),
    "eval-run-dir-in-pretrained": E("hydra.run.dir={shipped}",
                                    needles=("hydra.run.dir", "pretrained", "under shepherd/pretrained")),
    "train-dir-holds-a-run": T("hydra.run.dir={ppo_run}", needles=("hydra.run.dir", "ppo_run"), allowed="resume="),
    # a selector trained with commitment (selection_mappo_scratch) under the default preset's 10 nearest targets
    "eval-commit-with-nearest-targets": E("level=scaling", "controller=mappo",
                                          "controller.checkpoint=selection_mappo_scratch",
                                          needles=("controller.sensed_targets=10", "M=50", "or >= 50")),
    "train-commit-with-nearest-targets": T("algo=mappo_set", "algo.warm_start=null", "algo.warm_start_sizes=[]",
                                           "algo.commit=true", "algo.train_sizes=[[5,50,25,10]]",
                                           "algo.sensed_targets=10", selection=True,
                                           needles=("algo.sensed_targets=10", "[5, 50, 25, 10]", "M=50", "0 (every target)")),
    "train-commit-with-nearest-targets-at-the-level": T("algo=mappo_set", "algo.warm_start=null",
                                                        "algo.warm_start_sizes=[]", "algo.commit=true",
                                                        "algo.sensed_targets=3", selection=True,
                                                        needles=("algo.sensed_targets=3", "level.n_targets", "M=5",
                                                                 "0 (every target)")),
    "train-driver-is-selection": T("algo.driver=selection_mappo", selection=True,
                                   needles=("algo.driver", "selection_mappo.pt", "shepherd.driving.v1")),
    "train-driver-text": T("algo.driver={text}", selection=True, needles=("algo.driver", "text.pt")),
    "train-init-actor-selection": T("algo.init_actor=selection_mappo",
                                    needles=("algo.init_actor", "selection_mappo.pt", "shepherd.driving.v1")),
    "train-num-envs-zero": T("algo.num_envs=0", needles=("algo.num_envs", "0", "an integer >= 1")),
    "train-total-frames-zero": T("algo.total_frames=0", needles=("algo.total_frames", "0", "an integer >= 1")),
    "train-lr-negative": T("algo.lr=-1", needles=("algo.lr", "-1", "allowed > 0")),
    "train-gamma": T("algo.gamma=1.5", needles=("algo.gamma", "1.5", "in (0, 1]")),
    "train-algo-wrong-level": T("level=selection", needles=("algo.name", "ppo", "mappo")),
    "train-decision-steps-zero": T("algo.decision_steps=0", selection=True,
                                   needles=("algo.decision_steps", "0", "an integer >= 1")),
    "train-herder-separation-negative": T("algo.herder_separation=-1", selection=True,
                                          needles=("algo.herder_separation", "-1", ">= 0")),
    "train-warm-start-unknown": T("algo.warm_start=bc", selection=True, needles=("algo.warm_start", "bc", "p2p")),
    "train-validation-episodes": T("validation.episodes=0", needles=("validation.episodes", "0", "an integer >= 1")),
    "train-validation-final-episodes": T("validation.final_episodes=0",
                                         needles=("validation.final_episodes", "0", "an integer >= 1")),
    "train-validation-every-frames": T("validation.every_frames=0",
                                       needles=("validation.every_frames", "0", "an integer >= 1")),
    "train-validate-every-frames": T("algo.validate_every_frames=0",
                                     needles=("algo.validate_every_frames", "0", "an integer >= 1")),
    "train-feature-scale-zero": T("algo=dqn", "algo.feature_scale=0",
                                  needles=("algo.feature_scale", "0", "a finite number > 0")),
    "train-critic-input": T("algo.critic_input=state", selection=True,
                            needles=("algo.critic_input", "state", "global")),
    "train-target-success": T("validation.target_success=1.5",
                              needles=("validation.target_success", "1.5", "in [0, 1]")),
    "train-time-budget-zero": T("time_budget_s=0", needles=("time_budget_s", "0", "> 0 (s) or null")),
    "train-checkpoint-every-negative": T("checkpoint_every_s=-1", needles=("checkpoint_every_s", "-1", ">= 0 (s")),
    "train-seed-negative": T("seed=-3", needles=("seed", "-3", "[0, 4294967295]")),
    "train-env-dt-zero": T("env.physics.dt=0", needles=("env.physics.dt", "0", "a finite value > 0 (s)")),
    "train-eval-env-dt-negative": T("eval_env.physics.dt=-1",
                                    needles=("eval_env.physics.dt", "-1", "a finite value > 0 (s)")),
}


# --------------------------------------------------------------------------- the files the cases name
def _driving_blob() -> dict:
    return load_torch(shipped_policy_path("driving_ppo"))


def _selection_blob() -> dict:
    return load_torch(shipped_policy_path("selection_mappo"))


class _Mkdir:
    """Pickles as a call to ``os.mkdir``: loading it with ``weights_only=False`` would create ``path``."""

    def __init__(self, path: str):
        self.path = path

    def __reduce__(self):
        return os.mkdir, (self.path,)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory, train_cfg) -> dict[str, Path]:
    from shepherd.experiment.run_info import json_safe
    from shepherd.experiment.train_job import run

    d = tmp_path_factory.mktemp("bad_inputs")
    out: dict[str, Path] = {}

    def blob(name: str, content) -> None:
        out[name] = d / f"{name}.pt"
        torch.save(content, out[name])

    (d / "text.pt").write_text("hello, I am not a torch file\n")
    out["text"] = d / "text.pt"
    out["evil_marker"] = d / "evil_ran"
    blob("evil", {"format": "shepherd.driving.v1", "payload": _Mkdir(str(out["evil_marker"]))})
    raw = shipped_policy_path("driving_ppo").read_bytes()
    (d / "truncated.pt").write_bytes(raw[: len(raw) // 2])
    out["truncated"] = d / "truncated.pt"
    (d / "empty.pt").write_bytes(b"")
    out["empty"] = d / "empty.pt"
    out["adir"] = d / "adir"
    out["adir"].mkdir()
    b = _driving_blob()
    b["arch"]["hidden"] = [32, 32]
    blob("wrong_shapes", b)
    b = _driving_blob()
    del b["state_dict"]["net.10.weight"]
    blob("missing_weights", b)
    for name, value in (("nan", float("nan")), ("inf", float("inf"))):
        b = _driving_blob()
        b["state_dict"]["net.0.weight"][0, 0] = value
        blob(name, b)
    b = _driving_blob()
    b["format"] = "shepherd.driving.v2"
    blob("v2", b)
    b = _driving_blob()
    del b["arch"]
    blob("no_arch", b)
    b = _driving_blob()
    b["kind"] = "sac"
    blob("kind_sac", b)
    b = _driving_blob()
    b["arch"]["features"] = "spherical"
    blob("bad_arch", b)
    blob("a_list", [1, 2, 3])
    b = _selection_blob()
    b["driver"]["arch"]["hidden"] = [8]
    blob("bad_driver", b)
    b = _selection_blob()
    b["kind"] = "ppo"
    blob("selection_kind", b)

    # run directories for resume=
    out["ppo_run"] = d / "ppo_run"
    run(train_cfg("ppo", "algo.total_frames=128"), out["ppo_run"])
    ckpt = (out["ppo_run"] / "checkpoint.pt").read_bytes()
    state = load_torch(out["ppo_run"] / "checkpoint.pt")
    for name, content in (("garbage_run", b"garbage, not a checkpoint"), ("truncated_run", ckpt[: len(ckpt) // 3])):
        out[name] = d / name
        out[name].mkdir()
        (out[name] / "checkpoint.pt").write_bytes(content)
    out["evil_run"] = d / "evil_run"
    out["evil_run"].mkdir()
    torch.save({"config": _Mkdir(str(out["evil_marker"]))}, out["evil_run"] / "checkpoint.pt")
    out["empty_run"] = d / "empty_run"
    out["empty_run"].mkdir()
    out["no_config_run"] = d / "no_config_run"
    out["no_config_run"].mkdir()
    torch.save({k: v for k, v in state.items() if k != "config"}, out["no_config_run"] / "checkpoint.pt")
    # a checkpoint whose config is a dqn run's and whose learner state is the ppo run's
    out["foreign_run"] = d / "foreign_run"
    out["foreign_run"].mkdir()
    dqn = json_safe(OmegaConf.to_container(train_cfg("dqn"), resolve=True))
    torch.save({**state, "config": dqn}, out["foreign_run"] / "checkpoint.pt")
    return out



def _args(case: Case, files: dict[str, Path], run_dir: Path, shipped: Path | None = None) -> list[str]:
    names = {k: str(v) for k, v in files.items()}
    # the case's own hydra.run.dir, if any, comes later and wins
    return [f"hydra.run.dir={run_dir}", *(a.format(shipped=shipped, **names) for a in case.args)]


def _check(case: Case, code: int, stderr: str, files: dict[str, Path]) -> None:
    assert "Traceback" not in stderr, stderr
    assert code == case.code, f"exit status {code}, wanted {case.code}:\n{stderr}"
    for needle in case.needles:
        assert needle in stderr, f"{needle!r} not named in:\n{stderr}"
    if case.code == 2:
        lines = [line for line in stderr.splitlines() if line.strip()]
        assert len(lines) == 1, stderr
        assert lines[0].startswith(("config error: ", "output error: ")) and case.allowed in lines[0], lines[0]
    assert not files["evil_marker"].exists(), "the pickled os.mkdir ran"


def test_there_are_enough_cases() -> None:
    hydra = [k for k, c in CASES.items() if c.code == 1]
    assert len(CASES) >= 50 and len(hydra) <= 6, (len(CASES), hydra)
    assert sum(c.subprocess for c in CASES.values()) >= 4


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_one_clear_line(name: str, files, cli, tmp_path: Path, request, pretrained_listing) -> None:
    case = CASES[name]
    # {shipped}: the guarded copy of shepherd/pretrained (policy_io.PRETRAINED points at it)
    shipped = request.getfixturevalue("shipped_copy") if any("{shipped}" in a for a in case.args) else None
    before = pretrained_listing()
    code, stderr = cli(case.script, *_args(case, files, tmp_path / "run", shipped), *QUIET)
    _check(case, code, stderr, files)
    assert pretrained_listing() == before
    if case.script == "evaluate.py" and case.code == 2:
        assert not (tmp_path / "run" / "metrics.json").exists()


@pytest.mark.slow  # subprocesses; test_bad_input_is_one_clear_line runs the same cases in-process
@pytest.mark.parametrize("name", sorted(k for k, c in CASES.items() if c.subprocess))
def test_bad_input_end_to_end(name: str, files, run_script, tmp_path: Path) -> None:
    """The issue's tracebacks, through a fresh interpreter with Hydra's default logging."""
    case = CASES[name]
    proc = run_script(case.script, *_args(case, files, tmp_path / "run"), timeout=120)
    assert "Traceback" not in proc.stdout, proc.stdout
    _check(case, proc.returncode, proc.stderr, files)


# --------------------------------------------------------------------------- python -m entry points
@dataclass(frozen=True)
class ModuleCase:
    module: str  # python -m <module>
    argv: tuple[str, ...]  # {name}: a file of the ``files`` fixture; {tmp}: the test's directory;
    # {shipped}: the guarded copy of shepherd/pretrained (``shipped_copy``)
    needles: tuple[str, ...]  # what the line must name: the argument, the value, what is allowed
    kind: str = "config error"  # or "argument error" (argparse's own check), "output error" (a refused write)
    subprocess: bool = False  # also run end to end in a fresh interpreter


EXPORT, IMITATION, ROBOTARIUM = "shepherd.experiment.export", "shepherd.experiment.imitation", "shepherd.robotarium"
STATISTICS, FIGURES = "shepherd.experiment.statistics", "shepherd.experiment.figures"
REFERENCE, PAIR = "shepherd.suite.reference", "shepherd.experiment.pair"
ROBOT_RUN = ("--seeds", "1", "--horizon", "1", "--no-progress", "--figures", "none", "--no-trajectories")
MODULE_CASES: dict[str, ModuleCase] = {
    # ---- export: a missing run directory, a bad number, a refused write
    "export-run-dir-missing": ModuleCase(EXPORT, ("/nonexistent/run", "--out", "{tmp}/x.pt"),
                                         ("RUN_DIR='/nonexistent/run'", "allowed the directory of a train.py run"),
                                         subprocess=True),
    "export-run-dir-without-checkpoint": ModuleCase(EXPORT, ("{empty_run}", "--out", "{tmp}/x.pt"),
                                                    ("RUN_DIR=", "empty_run", "holds no run_info.json or checkpoint.pt",
                                                     "allowed the directory of a train.py run")),
    "export-best-without-policy": ModuleCase(EXPORT, ("{garbage_run}", "--out", "{tmp}/x.pt", "--which", "best"),
                                             ("RUN_DIR=", "garbage_run", "run_info.json or policy.pt", "allowed")),
    "export-episodes-zero": ModuleCase(EXPORT, ("{ppo_run}", "--out", "{tmp}/x.pt", "--episodes", "0"),
                                       ("--episodes=0", "allowed an integer >= 1")),
    "export-episodes-not-a-number": ModuleCase(EXPORT, ("{ppo_run}", "--out", "{tmp}/x.pt", "--episodes", "four"),
                                               ("--episodes", "invalid int value: 'four'", "--episodes EPISODES"),
                                               kind="argument error"),
    "export-which-unknown": ModuleCase(EXPORT, ("{ppo_run}", "--out", "{tmp}/x.pt", "--which", "latest"),
                                       ("--which", "'latest'", "{final,best}"), kind="argument error"),
    "export-out-missing": ModuleCase(EXPORT, ("{ppo_run}",), ("required: --out", "--out OUT"), kind="argument error"),
    "export-out-under-a-file": ModuleCase(EXPORT, ("{ppo_run}", "--out", "{text}/x.pt"),
                                          ("--out=", "text.pt", "is a file", "allowed a path in a writable directory")),
    "export-refused-write": ModuleCase(EXPORT, ("{ppo_run}", "--out", "{shipped}/driving_ppo.pt", "--which", "best"),
                                       ("--out=", "driving_ppo.pt", "under shepherd/pretrained",
                                        "allowed a path outside it", "--overwrite-shipped"), kind="output error"),
    # ---- pair: a missing or wrong-format policy file, a bad number, a refused write
    "pair-selector-missing": ModuleCase(PAIR, ("--selector", "/nonexistent/x.pt", "--driver", "driving_herd",
                                               "--out", "{tmp}/x.pt"),
                                        ("--selector='/nonexistent/x.pt'", "neither a file nor a shipped policy",
                                         "allowed a path or one of", "selection_mappo_set"), subprocess=True),
    "pair-driver-as-selector": ModuleCase(PAIR, ("--selector", "driving_herd", "--driver", "driving_herd",
                                                 "--out", "{tmp}/x.pt"),
                                          ("--selector=", "driving_herd.pt", "lacks the field(s) ['driver']",
                                           "allowed a file with")),
    "pair-selector-as-driver": ModuleCase(PAIR, ("--selector", "selection_mappo_set", "--driver", "selection_mappo",
                                                 "--out", "{tmp}/x.pt"),
                                          ("--driver=", "selection_mappo.pt", "kind='mappo'",
                                           "allowed one of ['ppo', 'dqn']")),
    "pair-selector-text": ModuleCase(PAIR, ("--selector", "{text}", "--driver", "driving_herd", "--out", "{tmp}/x.pt"),
                                     ("--selector=", "text.pt", "not a readable torch file", "allowed")),
    "pair-driver-missing": ModuleCase(PAIR, ("--selector", "selection_mappo_set", "--driver", "no_such_driver",
                                             "--out", "{tmp}/x.pt"),
                                      ("--driver='no_such_driver'", "allowed a path or one of", "driving_herd_robust")),
    "pair-episodes-zero": ModuleCase(PAIR, ("--selector", "selection_mappo_set", "--driver", "driving_herd",
                                            "--out", "{tmp}/x.pt", "--episodes", "0"),
                                     ("--episodes=0", "allowed an integer >= 1")),
    "pair-seed-negative": ModuleCase(PAIR, ("--selector", "selection_mappo_set", "--driver", "driving_herd",
                                            "--out", "{tmp}/x.pt", "--seed", "-1"),
                                     ("--seed=-1", "allowed an integer in [0, 4294967295]")),
    "pair-episodes-not-a-number": ModuleCase(PAIR, ("--selector", "selection_mappo_set", "--driver", "driving_herd",
                                                    "--out", "{tmp}/x.pt", "--episodes", "many"),
                                             ("--episodes", "invalid int value: 'many'", "--episodes EPISODES"),
                                             kind="argument error"),
    "pair-selector-argument-missing": ModuleCase(PAIR, ("--driver", "driving_herd", "--out", "{tmp}/x.pt"),
                                                 ("required: --selector", "--selector SELECTOR"),
                                                 kind="argument error"),
    "pair-out-under-a-file": ModuleCase(PAIR, ("--selector", "selection_mappo_set", "--driver", "driving_herd",
                                               "--out", "{text}/x.pt"),
                                        ("--out=", "text.pt", "is a file", "allowed a path in a writable directory")),
    "pair-refused-write": ModuleCase(PAIR, ("--selector", "selection_mappo_set", "--driver", "driving_herd",
                                            "--out", "{shipped}/selection_mappo.pt"),
                                     ("--out=", "selection_mappo.pt", "under shepherd/pretrained",
                                      "allowed a path outside it", "--overwrite-shipped"), kind="output error"),
    # ---- imitation
    "imitation-out-missing": ModuleCase(IMITATION, (), ("required: --out", "--out OUT"), kind="argument error",
                                        subprocess=True),
    "imitation-steps-zero": ModuleCase(IMITATION, ("--out", "{tmp}/d.pt", "--steps", "0"),
                                       ("--steps=0", "allowed an integer >= 1")),
    "imitation-episodes-negative": ModuleCase(IMITATION, ("--out", "{tmp}/d.pt", "--episodes", "-2"),
                                              ("--episodes=-2", "allowed an integer >= 1")),
    "imitation-samples-not-a-number": ModuleCase(IMITATION, ("--out", "{tmp}/d.pt", "--samples", "many"),
                                                 ("--samples", "invalid int value: 'many'", "--samples SAMPLES"),
                                                 kind="argument error"),
    "imitation-seed-negative": ModuleCase(IMITATION, ("--out", "{tmp}/d.pt", "--seed", "-1"),
                                          ("--seed=-1", "[0, 4294967295]")),
    "imitation-goal-radius-negative": ModuleCase(IMITATION, ("--out", "{tmp}/d.pt", "--goal-radii", "-1", "5"),
                                                 ("--goal-radii=[-1.0, 5.0]", "allowed finite radii > 0")),
    "imitation-aim-fraction": ModuleCase(IMITATION, ("--out", "{tmp}/d.pt", "--goal-radii", "5", "--aim-fraction",
                                                     "1.5"), ("--aim-fraction=1.5", "allowed (0, 1]")),
    "imitation-out-under-a-file": ModuleCase(IMITATION, ("--out", "{text}/d.pt"),
                                             ("--out=", "text.pt", "is a file",
                                              "allowed a path in a writable directory")),
    "imitation-refused-write": ModuleCase(IMITATION, ("--out", "{shipped}/driving_herd.pt"),
                                          ("--out=", "driving_herd.pt", "under shepherd/pretrained",
                                           "allowed a path outside it", "--overwrite-shipped"), kind="output error"),
    # ---- robotarium (tests/robotarium/test_robotarium_run.py checks its other arguments)
    "robotarium-checkpoint-missing": ModuleCase(ROBOTARIUM, ("--checkpoint", "/nonexistent/x.pt", "--out", "{tmp}/r",
                                                             *ROBOT_RUN),
                                                ("--checkpoint='/nonexistent/x.pt'", "allowed a path or one of",
                                                 "selection_mappo"), subprocess=True),
    "robotarium-checkpoint-text": ModuleCase(ROBOTARIUM, ("--checkpoint", "{text}", "--out", "{tmp}/r", *ROBOT_RUN),
                                             ("--checkpoint=", "text.pt", "not a readable torch file", "allowed")),
    "robotarium-first-seed-negative": ModuleCase(ROBOTARIUM, ("--first-seed", "-1", "--out", "{tmp}/r", *ROBOT_RUN),
                                                 ("--first-seed=-1", "allowed an integer >= 0")),
    "robotarium-horizon-not-a-number": ModuleCase(ROBOTARIUM, ("--horizon", "soon", "--out", "{tmp}/r"),
                                                  ("--horizon", "invalid float value: 'soon'", "--horizon HORIZON"),
                                                  kind="argument error"),
    "robotarium-refused-write": ModuleCase(ROBOTARIUM, ("--out", "{shipped}", *ROBOT_RUN),
                                           ("--out=", "run_info.json", "under shepherd/pretrained",
                                            "allowed a path outside it"), kind="output error"),
    # ---- statistics and figures
    "statistics-missing": ModuleCase(STATISTICS, ("/nonexistent/a", "{tmp}"),
                                     ("A='/nonexistent/a' does not exist", "allowed an evaluate.py output directory"),
                                     subprocess=True),
    "statistics-not-an-evaluation": ModuleCase(STATISTICS, ("{ppo_run}", "{ppo_run}"),
                                               ("A=", "ppo_run", "holds no episodes.csv", "allowed")),
    "reference-unknown-argument": ModuleCase(REFERENCE, ("--overwrite",), ("unrecognized arguments: --overwrite",
                                                                        "allowed", "[--check]"), kind="argument error"),
    "statistics-one-argument": ModuleCase(STATISTICS, ("{tmp}",), ("required: B", "A B"), kind="argument error"),
    "figures-runs-missing": ModuleCase(FIGURES, ("driving", "--runs", "/nonexistent/run", "--out", "{tmp}/f"),
                                       ("--runs: '/nonexistent/run' holds no progress.csv",
                                        "allowed train.py run directories")),
    "figures-episode-seed-negative": ModuleCase(FIGURES, ("driving", "--episode-seed", "-1", "--out", "{tmp}/f"),
                                                ("--episode-seed=-1", "[0, 4294967295]")),
    "figures-policy-unknown": ModuleCase(FIGURES, ("field", "--policies", "nope", "--out", "{tmp}/f"),
                                         ("--policies='nope'", "allowed a path or one of ['driving_dqn'")),
    "figures-out-under-a-file": ModuleCase(FIGURES, ("field", "--out", "{text}/f"),
                                           ("--out=", "text.pt", "is a file", "allowed a writable directory")),
}


def _module_argv(case: ModuleCase, files: dict[str, Path], tmp: Path, shipped: Path | None) -> list[str]:
    return [a.format(tmp=tmp, shipped=shipped, **{k: str(v) for k, v in files.items()}) for a in case.argv]


def _check_module(case: ModuleCase, code: int, stderr: str, tmp: Path) -> None:
    assert "Traceback" not in stderr, stderr
    assert code == 2, f"exit status {code}, wanted 2:\n{stderr}"
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"{case.kind}: ") and "allowed" in lines[0], lines[0]
    for needle in case.needles:
        assert needle in lines[0], f"{needle!r} not named in:\n{lines[0]}"
    assert not [p for p in tmp.iterdir() if p.name != "r"] and not list((tmp / "r").glob("*")), "nothing written"


def test_every_entry_point_has_each_kind_of_bad_input() -> None:
    """Every ``python -m`` entry point under shepherd/ has cases here; the four that write policies
    or runs have a missing path, a bad number and a refused write."""
    package = Path(__file__).resolve().parents[2] / "shepherd"
    entry = {".".join(p.relative_to(package.parent).with_suffix("").parts).removesuffix(".__main__")
             for p in package.rglob("*.py") if 'if __name__ == "__main__":' in p.read_text()}
    assert entry == {c.module for c in MODULE_CASES.values()}, entry
    for module in (EXPORT, IMITATION, ROBOTARIUM, PAIR):
        kinds = {c.kind for c in MODULE_CASES.values() if c.module == module}
        assert kinds == {"config error", "argument error", "output error"}, (module, kinds)
    assert sum(c.subprocess for c in MODULE_CASES.values()) >= 4


@pytest.mark.parametrize("name", sorted(MODULE_CASES))
def test_entry_point_bad_input_is_one_clear_line(name: str, files, tmp_path: Path, request, pretrained_listing,
                                                 capsys: pytest.CaptureFixture) -> None:
    """``main(argv)`` of the module, in this process: one line, exit status 2, nothing written (not
    even in the guarded copy of shepherd/pretrained a refused write aims at)."""
    import importlib

    case = MODULE_CASES[name]
    shipped = request.getfixturevalue("shipped_copy") if any("{shipped}" in a for a in case.argv) else None
    before = pretrained_listing()
    main = importlib.import_module(case.module + (".__main__" if case.module == ROBOTARIUM else "")).main
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main(_module_argv(case, files, tmp_path, shipped))
    _check_module(case, exit_.value.code, capsys.readouterr().err, tmp_path)
    assert pretrained_listing() == before


@pytest.mark.slow  # subprocesses; test_entry_point_bad_input_is_one_clear_line runs the same cases in-process
@pytest.mark.parametrize("name", sorted(k for k, c in MODULE_CASES.items() if c.subprocess))
def test_entry_point_bad_input_end_to_end(name: str, files, run_script, tmp_path: Path) -> None:
    case = MODULE_CASES[name]
    proc = run_script("-m", case.module, *_module_argv(case, files, tmp_path, None), timeout=120)
    assert "Traceback" not in proc.stdout, proc.stdout
    _check_module(case, proc.returncode, proc.stderr, tmp_path)


# --------------------------------------------------------------------------- loaders, in-process
@pytest.mark.parametrize("fraction", [0.0, 0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.999])
def test_every_truncation_of_a_policy_is_a_policy_file_error(fraction: float, tmp_path: Path) -> None:
    raw = shipped_policy_path("driving_ppo").read_bytes()
    path = tmp_path / "cut.pt"
    path.write_bytes(raw[: int(len(raw) * fraction)])
    with pytest.raises(PolicyFileError, match=r"^algo\.driver='.*cut\.pt'.*allowed"):
        resolve_policy(path, key="algo.driver")


def test_resolved_path_carries_its_key_to_the_loaders(files) -> None:
    path = resolve_policy("selection_mappo", key="baseline.checkpoint")
    assert path == shipped_policy_path("selection_mappo") and isinstance(path, Path)
    with pytest.raises(PolicyFileError, match=r"^baseline\.checkpoint='.*selection_mappo\.pt' is not a "
                                              r"shepherd\.driving\.v1 file .*allowed a driving policy"):
        load_driving_policy(path)
    with pytest.raises(PolicyFileError, match=r"^controller\.checkpoint="):  # an explicit key wins
        load_driving_policy(path, key="controller.checkpoint")


# --------------------------------------------------------------------------- nothing half-written
def _only(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def test_failed_rename_leaves_the_old_file_and_no_temp_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = write_json(tmp_path / "metrics.json", {"old": 1})

    def no_space(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("shepherd.policy_io.os.replace", no_space)
    with pytest.raises(WriteError, match=r"metrics\.json.*No space left on device") as info:
        write_json(target, {"new": 2})
    assert isinstance(info.value, OSError) and info.value.errno == errno.ENOSPC
    assert target.read_text() == '{\n  "old": 1\n}\n'
    assert _only(tmp_path) == ["metrics.json"]


def test_disk_full_mid_write_leaves_the_old_file_and_no_temp_file(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    target = save_torch({"w": torch.ones(3)}, tmp_path / "checkpoint.pt")
    before = target.read_bytes()
    real_save = torch.save

    def half_then_full(obj, f, *a, **kw):
        f.write(b"PK\x03\x04 half a zip")  # some bytes reach the temp file, then the disk is full
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(torch, "save", half_then_full)
    with pytest.raises(WriteError, match="checkpoint.pt"):
        save_torch({"w": torch.zeros(3)}, target)
    monkeypatch.setattr(torch, "save", real_save)
    assert target.read_bytes() == before
    assert _only(tmp_path) == ["checkpoint.pt"]
    torch.testing.assert_close(load_torch(target)["w"], torch.ones(3))


def test_a_bug_in_the_writer_is_not_a_write_error(tmp_path: Path) -> None:
    """Only the OS refusing a write is a WriteError: anything else keeps its own type (and traceback)."""
    def buggy(f):
        f.write(b"partial")
        raise ZeroDivisionError("a bug")

    with pytest.raises(ZeroDivisionError):
        write_atomic(tmp_path / "x.txt", buggy)
    assert _only(tmp_path) == []


def test_a_directory_that_is_a_file_is_a_write_error(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(WriteError, match=r"file/sub/out\.json"):
        write_json(tmp_path / "file" / "sub" / "out.json", {"a": 1})


def test_evaluate_with_a_full_disk_is_one_line_and_writes_nothing(tmp_path: Path, compose, capsys,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    from shepherd.experiment.evaluate_job import run
    from shepherd.experiment.hydra_setup import run_job

    cfg = compose("evaluate", ["level=driving", "controller=p2p", *EVAL])
    run_dir = tmp_path / "run"

    def no_space(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("shepherd.policy_io.os.replace", no_space)
    with pytest.raises(SystemExit) as info:
        run_job(run, cfg, run_dir)
    assert info.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("output error: hydra.run.dir="), lines
    assert str(run_dir) in lines[0] and "No space left on device" in lines[0] and "allowed" in lines[0]
    assert _only(run_dir) == [], "no result and no temp file"
