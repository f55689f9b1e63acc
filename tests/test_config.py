"""Tests of the Hydra configs of ``evaluate.py`` and of their validation.

Every combination of level x env x controller composes against the structured schema and
builds a scenario and a controller; out-of-range values fail before anything runs, with a
:class:`shepherd.config.ConfigError` that names the key and the allowed range; type errors are
caught by Hydra/OmegaConf at composition; and the command line turns a ``ConfigError`` into a
one-line message and a non-zero exit status, without a traceback.
"""

from __future__ import annotations

import math

import pytest
from hydra.errors import ConfigCompositionException, MissingConfigException
from omegaconf import OmegaConf

from shepherd.config import ConfigError, build_goal, build_scenario, validate_scenario
from shepherd.controllers import LamaController, P2PController, make_controller
from shepherd.physics.goal import LinearGoal, SigmoidGoal, StaticGoal


@pytest.fixture
def compose(compose):
    """``compose(*overrides)``: the ``evaluate`` config with ``overrides``, composed as ``evaluate.py`` would."""
    return lambda *overrides: compose("evaluate", list(overrides))


@pytest.fixture
def scenario(compose):
    """The scenario of the default ``evaluate`` config."""
    cfg = compose()
    return build_scenario(cfg.level, cfg.env)


# --------------------------------------------------------------------------- composition

LEVELS = {"driving": (1, 1, 60.0), "selection": (2, 5, 150.0)}
ENVS = {"validation": (0.01, 40.0), "training": (0.05, 0.0)}
CONTROLLER_TYPES = {"p2p": P2PController, "lama": LamaController}


@pytest.mark.parametrize("controller", sorted(CONTROLLER_TYPES))
@pytest.mark.parametrize("env", sorted(ENVS))
@pytest.mark.parametrize("level", sorted(LEVELS))
def test_every_config_composes_and_builds(level, env, controller, compose):
    cfg = compose(f"level={level}", f"env={env}", f"controller={controller}")

    n, m, horizon = LEVELS[level]
    assert cfg.level.name == level
    assert cfg.level.n_herders == n
    assert cfg.level.n_targets == m
    assert cfg.level.horizon == pytest.approx(horizon)
    assert cfg.level.containment_time == pytest.approx(10.0)
    assert cfg.level.chi_star == pytest.approx(0.99)

    dt, alpha = ENVS[env]
    assert cfg.env.physics.dt == pytest.approx(dt)
    assert cfg.env.physics.alpha == pytest.approx(alpha)
    # the rest of Table A1 is shared by both envs (training only overrides dt and alpha)
    assert cfg.env.physics.sigma == pytest.approx(3.0)
    assert cfg.env.physics.beta == pytest.approx(40.0)
    assert cfg.env.physics.zeta == pytest.approx(4.0)
    assert cfg.env.physics.v_h == pytest.approx(12.0)
    assert cfg.env.start_radius == pytest.approx(25.0)
    assert cfg.env.goal.radius == pytest.approx(5.0)
    assert cfg.env.goal.trajectory == "static"
    assert list(cfg.env.goal.center) == [0.0, 0.0]

    assert cfg.controller.name == controller
    assert cfg.baseline.name == "p2p"  # composed from controller/p2p
    # top-level defaults of evaluate.yaml
    assert cfg.episodes == 1000
    assert cfg.seed == 0
    assert cfg.batch_size is None
    assert cfg.compare is None

    scenario = build_scenario(cfg.level, cfg.env)
    assert scenario.n_herders == n and scenario.n_targets == m
    assert scenario.horizon == pytest.approx(horizon)
    assert scenario.physics.dt == pytest.approx(dt)
    assert scenario.physics.alpha == pytest.approx(alpha)
    assert scenario.goal_radius == pytest.approx(5.0)
    assert scenario.start_radius == pytest.approx(25.0)
    assert scenario.horizon_steps == round(horizon / dt)
    assert scenario.containment_steps == round(10.0 / dt)

    ctrl = make_controller(cfg.controller, scenario)
    assert isinstance(ctrl, CONTROLLER_TYPES[controller])
    assert isinstance(build_goal(cfg.env), StaticGoal)


def test_controller_parameters_from_the_schema(compose, scenario):
    p2p = make_controller(compose("controller=p2p").controller, scenario)
    assert p2p.params.decision_interval == pytest.approx(0.3)
    assert p2p.params.behind_distance == pytest.approx(1.5)
    assert p2p.params.park_margin == pytest.approx(2.0)
    lama = make_controller(compose("controller=lama").controller, scenario)
    assert lama.params.gain == pytest.approx(8.0)
    assert lama.params.delta == pytest.approx(1.5)
    assert math.isinf(lama.params.sensing_radius)


def test_command_line_overrides_reach_the_scenario_and_controller(compose):
    cfg = compose("level=driving", "env=training", "level.horizon=3", "env.goal.radius=7.5",
                  "controller=lama", "controller.gain=2.0", "episodes=5", "batch_size=2")
    scenario = build_scenario(cfg.level, cfg.env)
    assert scenario.horizon == pytest.approx(3.0)
    assert scenario.goal_radius == pytest.approx(7.5)
    assert scenario.physics.dt == pytest.approx(0.05)
    assert scenario.horizon_steps == 60
    assert make_controller(cfg.controller, scenario).params.gain == pytest.approx(2.0)
    assert cfg.episodes == 5 and cfg.batch_size == 2


def test_moving_goal_configs_build(compose):
    cfg = compose("env.goal.trajectory=linear", "env.goal.velocity=[0.1,0.0]")
    goal = build_goal(cfg.env)
    assert isinstance(goal, LinearGoal)
    build_scenario(cfg.level, cfg.env)
    cfg = compose("env.goal.trajectory=sigmoid")
    assert isinstance(build_goal(cfg.env), SigmoidGoal)
    build_scenario(cfg.level, cfg.env)


# --------------------------------------------------------------------------- range errors

# (overrides, key named in the message, fragment of the allowed range)
SCENARIO_ERRORS = [
    (["env.physics.dt=-1"], "env.physics.dt", "> 0"),
    (["env.physics.dt=0"], "env.physics.dt", "> 0"),
    (["env.physics.dt=0.0"], "env.physics.dt", "> 0"),
    (["level.n_herders=0"], "level.n_herders", ">= 1"),
    (["level.n_targets=0"], "level.n_targets", ">= 1"),
    (["level.n_herders=-2"], "level.n_herders", ">= 1"),
    (["env.goal.radius=25"], "env.goal.radius", "env.start_radius"),
    (["env.goal.radius=30"], "env.goal.radius", "env.start_radius"),
    (["env.goal.radius=0"], "env.goal.radius", "(0,"),
    (["env.goal.trajectory=circle"], "env.goal.trajectory", "static"),
    (["level.chi_star=1.5"], "level.chi_star", "(0, 1]"),
    (["level.chi_star=0"], "level.chi_star", "(0, 1]"),
    (["env.physics.sigma=-1"], "env.physics.sigma", ">= 0"),
    (["env.physics.beta=-0.5"], "env.physics.beta", ">= 0"),
    (["level.horizon=0"], "level.horizon", "> 0"),
    (["level.containment_time=-1"], "level.containment_time", ">= 0"),
    (["env.physics.v_h=0"], "env.physics.v_h", "> 0"),
    (["env.start_radius=-1"], "env.start_radius", "> 0"),
]


@pytest.mark.parametrize("overrides, key, allowed", SCENARIO_ERRORS, ids=lambda x: str(x))
def test_out_of_range_scenario_raises_config_error(overrides, key, allowed, compose):
    cfg = compose(*overrides)
    with pytest.raises(ConfigError) as info:
        build_scenario(cfg.level, cfg.env)
    msg = str(info.value)
    assert key in msg, msg
    assert "allowed" in msg and allowed in msg, msg
    with pytest.raises(ConfigError):
        validate_scenario(cfg.level, cfg.env)


def test_goal_radius_equal_to_start_radius_names_both(compose):
    cfg = compose("env.start_radius=10", "env.goal.radius=10")
    with pytest.raises(ConfigError, match=r"env\.goal\.radius") as info:
        build_scenario(cfg.level, cfg.env)
    assert "10" in str(info.value)


def test_unknown_goal_trajectory_lists_the_allowed_ones(compose):
    cfg = compose("env.goal.trajectory=circle")
    with pytest.raises(ConfigError) as info:
        build_scenario(cfg.level, cfg.env)
    msg = str(info.value)
    assert "'circle'" in msg
    for name in ("static", "linear", "sigmoid"):
        assert name in msg, msg
    with pytest.raises(ConfigError, match=r"env\.goal\.trajectory"):
        build_goal(cfg.env)


def test_unknown_controller_name_raises_config_error(compose, scenario):
    # a plain name is reported under the key it was given as, a mapping under its ``name``
    for bad, key in (("foo", "controller="), ({"name": "foo"}, "controller.name"), ("foo", "baseline=")):
        with pytest.raises(ConfigError) as info:
            make_controller(bad, scenario, key=key.rstrip("="))
        msg = str(info.value)
        assert key in msg and "'foo'" in msg, msg
        assert "lama" in msg and "p2p" in msg, msg
    cfg = compose("controller.name=foo")
    with pytest.raises(ConfigError, match=r"controller\.name"):
        make_controller(cfg.controller, scenario)


def test_unknown_controller_group_fails_at_compose(compose):
    with pytest.raises(MissingConfigException, match="controller/foo") as info:
        compose("controller=foo")
    assert "Available options in 'controller'" in str(info.value) and "\tp2p" in str(info.value), str(info.value)


@pytest.mark.parametrize("controller, param", [("p2p", "gain"), ("lama", "foo"), ("p2p", "foo")])
def test_unknown_controller_parameter_raises_config_error(controller, param, compose, scenario):
    # without "+", Hydra rejects the key against the controller's schema when it composes
    with pytest.raises(ConfigCompositionException, match=rf"controller\.{param}") as info:
        compose(f"controller={controller}", f"controller.{param}=1.0")
    schema = {"p2p": "P2PParamsConfig", "lama": "LamaParamsConfig"}[controller]
    assert f"Key '{param}' not in '{schema}'" in str(info.value.__cause__), info.value.__cause__
    # an appended key ("+") composes; the controller's parameter check names it
    cfg = compose(f"controller={controller}", f"+controller.{param}=1.0")
    with pytest.raises(ConfigError) as info:
        make_controller(cfg.controller, scenario)
    msg = str(info.value)
    assert f"controller.{param}" in msg, msg
    assert "allowed" in msg, msg
    # the allowed list names the real parameters
    assert ("decision_interval" if controller == "p2p" else "sensing_radius") in msg, msg


@pytest.mark.parametrize("controller, param", [("p2p", "k_radial"), ("lama", "gain"), ("lama", "delta")])
def test_negative_controller_parameter_raises_config_error(controller, param, compose, scenario):
    cfg = compose(f"controller={controller}", f"controller.{param}=-1")
    with pytest.raises(ConfigError) as info:
        make_controller(cfg.controller, scenario)
    msg = str(info.value)
    assert f"controller.{param}" in msg and ">= 0" in msg, msg


# override -> (the key the error names, what it says is allowed)
JOB_ERRORS = {"env.physics.dt=-1": ("env.physics.dt", "a finite value > 0 (s)"),
              "level.n_targets=0": ("level.n_targets", "an integer >= 1"),
              "level.chi_star=2": ("level.chi_star", "in (0, 1]"),
              "+controller.foo=1": ("controller.foo", "allowed ['checkpoint', 'decision_interval'"),
              "controller.name=foo": ("controller.name", "allowed one of ['dqn'"),
              "baseline=foo": ("baseline", "allowed one of ['dqn'"),
              "+baseline.foo=1": ("baseline.foo", "'decision_interval', 'k_angular', 'k_radial'"),
              "baseline.k_radial=-1": ("baseline.k_radial", "allowed >= 0"),
              "episodes=0": ("episodes", "an integer >= 1"), "batch_size=0": ("batch_size", "an integer >= 1 or null"),
              "compare=[p2p,foo]": ("compare='foo'", "'lama', 'mappo'"),
              "compare=[p2p,p2p]": ("compare", "allowed distinct controller names")}


@pytest.mark.parametrize("override", sorted(JOB_ERRORS))
def test_job_fails_at_start_before_writing_anything(tmp_path, override, compose):
    """``evaluate.py``'s job validates everything before it creates the run directory."""
    from shepherd.experiment.evaluate_job import run

    key, allowed = JOB_ERRORS[override]
    base = ["progress=false", "video=false", "plots=false", "level.horizon=0.05"]
    if not override.startswith("episodes="):
        base.append("episodes=2")
    cfg = compose(override, *base)
    out = tmp_path / "run"
    with pytest.raises(ConfigError) as info:
        run(cfg, out)
    assert key in str(info.value) and allowed in str(info.value), str(info.value)
    assert not out.exists()


# --------------------------------------------------------------------------- type errors


# override -> what OmegaConf's error says is allowed (the schema's type, or the schema that lacks the key)
TYPE_ERRORS = {"env.physics.dt=abc": "could not be converted to Float",
               "level.n_herders=two": "could not be converted to Integer",
               "level.n_targets=1.5": "could not be converted to Integer",
               "episodes=many": "could not be converted to Integer", "video=maybe": "is not a valid bool",
               "level.nonexistent=1": "not in 'LevelConfig'",
               "controller.foo=1": "not in 'HierarchyParamsConfig'",
               "baseline.foo=1": "not in 'P2PParamsConfig'",
               "baseline.decision_interval=soon": "could not be converted to Float"}


@pytest.mark.parametrize("override", sorted(TYPE_ERRORS))
def test_type_errors_fail_at_compose(override, compose):
    with pytest.raises(ConfigCompositionException) as info:
        compose(override)
    # Hydra wraps OmegaConf's validation error: it names the offending key, the cause what is allowed
    assert override.split("=")[0] in str(info.value), str(info.value)
    assert TYPE_ERRORS[override] in str(info.value.__cause__), str(info.value.__cause__)


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


# --------------------------------------------------------------------------- command line


@pytest.mark.slow  # evaluate.py in a subprocess (tests/experiment/test_bad_inputs.py runs such cases in-process)
def test_cli_config_error_is_one_line_without_traceback(tmp_path, run_script):
    run_dir = tmp_path / "run"
    proc = run_script("evaluate.py", "env.physics.dt=-1", "episodes=2", "progress=false", "video=false",
                      f"hydra.run.dir={run_dir}")
    assert proc.returncode != 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stdout, proc.stdout
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "env.physics.dt" in lines[0], lines[0]
    assert "> 0" in lines[0], lines[0]
    assert not (run_dir / "metrics.json").exists()


def test_omegaconf_schema_is_structured(compose):
    """Composed configs are typed by the dataclass schema (so wrong types cannot slip through)."""
    cfg = compose()
    assert OmegaConf.is_struct(cfg) or OmegaConf.get_type(cfg.level).__name__ == "LevelConfig"
    assert OmegaConf.get_type(cfg.env.physics).__name__ == "PhysicsConfig"


# --------------------------------------------------------------------------- the baseline


def test_baseline_is_composed_like_a_controller(compose, scenario):
    """``baseline`` is ``controller/p2p`` by default: its keys override, a plain name or null replaces it."""
    from shepherd.experiment.evaluate_job import controller_configs

    def built(*overrides):
        configs = controller_configs(compose(*overrides))
        return {name: make_controller(values, scenario, key) for name, (key, values) in configs.items()}

    default = built()
    assert list(default) == ["mappo", "p2p"]
    assert default["p2p"].params.decision_interval == pytest.approx(0.3)
    tuned = built("baseline.decision_interval=0.5", "baseline.k_radial=4")
    assert tuned["p2p"].params.decision_interval == pytest.approx(0.5) and tuned["p2p"].params.k_radial == 4.0
    assert tuned["p2p"].schedule.decision_steps == 50  # 0.5 s at the validation dt = 0.01 s
    assert list(built("baseline=null")) == ["mappo"]
    assert isinstance(built("baseline=lama")["lama"], LamaController)
    assert isinstance(built("controller@baseline=lama")["lama"], LamaController)
    # the controller wins a tie with the baseline; compare= names take each one's composed overrides
    assert list(built("controller=p2p", "controller.k_radial=2")) == ["p2p"]
    compared = built("compare=[lama,p2p]", "baseline.k_radial=3")
    assert list(compared) == ["lama", "p2p"] and compared["p2p"].params.k_radial == 3.0
