"""Every controller's preset, ``conf/controller/<name>.yaml``: its schema, every key stated and
commented, the same values through Hydra and through a bare name, and those values reaching the
controller that is built."""

from __future__ import annotations

import dataclasses
import re

import pytest
from omegaconf import OmegaConf

from shepherd.config import ConfigError
from shepherd.controllers import (CONTROLLERS, PRESETS, HierarchyParams, LamaParams, LearnedParams, P2PParams,
                                  PiersonSchwagerParams, RandomCommitParams, make_controller, preset,
                                  register_controller, schema_name)
from shepherd.physics.simulator import ScenarioParams

BUILT_IN = sorted(p.stem for p in PRESETS.glob("*.yaml"))


def test_every_preset_file_is_a_registered_controller_and_back() -> None:
    assert set(BUILT_IN) <= set(CONTROLLERS)
    assert {"p2p", "lama", "pierson_schwager", "ppo", "dqn", "mappo", "dqn_ps", "mappo_scratch"} <= set(BUILT_IN)
    # names that are neither a preset nor a registered controller
    retired = {"mappo_set", "mappo_robust", "mappo_set_robust", "mappo_commit"}
    assert not retired & (set(BUILT_IN) | set(CONTROLLERS))


@pytest.mark.parametrize("name", BUILT_IN)
def test_preset_names_its_schema_and_states_every_key_with_a_comment(name: str) -> None:
    path = PRESETS / f"{name}.yaml"
    raw = OmegaConf.to_container(OmegaConf.load(path))
    params_cls = CONTROLLERS[name][1]
    assert raw["defaults"] == [f"/controller_schema/{schema_name(params_cls)}@_here_", "_self_"]
    assert raw["name"] == name
    fields = [f.name for f in dataclasses.fields(params_cls)]
    assert [k for k in raw if k not in ("defaults", "name")] == fields, "every key, in the schema's order"
    commented = {m[1] for m in re.finditer(r"^(\w+):[^#\n]*#\s*\S", path.read_text(), re.MULTILINE)}
    assert set(fields) <= commented, f"keys without a comment: {sorted(set(fields) - commented)}"


@pytest.mark.parametrize("name", BUILT_IN)
def test_hydra_composes_the_preset_a_bare_name_reads(compose, name: str) -> None:
    cfg = compose("evaluate", [f"controller={name}", f"controller@baseline={name}"])
    assert OmegaConf.to_container(cfg.controller) == {**preset(name), "name": name}
    assert OmegaConf.to_container(cfg.baseline) == OmegaConf.to_container(cfg.controller)


@pytest.mark.parametrize("name, params_cls", [("p2p", P2PParams), ("lama", LamaParams),
                                               ("pierson_schwager", PiersonSchwagerParams), ("ppo", LearnedParams),
                                               ("dqn", LearnedParams), ("random_commit", RandomCommitParams),
                                               ("dqn_ps", HierarchyParams)])
def test_a_preset_that_only_names_its_schema_has_the_python_defaults(name: str, params_cls: type) -> None:
    """The baselines' and drivers' presets state the dataclass defaults: the Python API (``P2PParams()``)
    and ``controller=p2p`` run the same controller."""
    assert preset(name) == {"name": name, **dataclasses.asdict(params_cls())}


def _scenario(n: int = 2, m: int = 5) -> ScenarioParams:
    return ScenarioParams(n_herders=n, n_targets=m)


def test_a_bare_name_builds_its_preset_and_keys_override_it() -> None:
    """``compare=[mappo]`` (a bare name) gets the preset's values, not the schema's defaults."""
    defaults = HierarchyParams()
    assert (defaults.herder_separation, defaults.decision_interval, defaults.sensed_targets) == (0.0, 0.0, None)
    ctrl = make_controller("mappo", _scenario())
    assert ctrl.separation == 1.0 and ctrl.schedule.decision_steps == 5  # 0.05 s at dt = 0.01
    assert ctrl.selector.net.sensing.targets == 10 and ctrl.selector.net.sensing.herders == 3
    assert ctrl.lookahead is None
    robust = make_controller({"name": "mappo", "herder_separation": 2.0, "lookahead": 0.25}, _scenario())
    assert robust.separation == 2.0 and robust.lookahead is not None and robust.lookahead.seconds == 0.25
    assert robust.schedule.decision_steps == 5 and robust.selector.net.sensing.targets == 10  # the rest: the preset
    over = make_controller({"name": "mappo", "herder_separation": 0.0, "sensed_targets": None}, _scenario())
    assert over.separation == 0.0 and over.selector.net.sensing.targets == 0  # as the policy trained: all
    assert over.selector.net.sensing.herders == 3


def test_sensing_keys_on_an_mlp_selector_are_refused_with_the_allowed_value() -> None:
    with pytest.raises(ConfigError, match=r"controller\.sensed_targets=3 sets .*MLP selector.*allowed null"):
        make_controller({"name": "mappo_paper", "sensed_targets": 3}, _scenario())
    with pytest.raises(ConfigError, match=r"controller\.sensing_radius=5\.0 .*allowed null"):
        make_controller({"name": "dqn_ps", "sensing_radius": 5.0}, _scenario())
    # under the mappo preset an MLP file (a user's train.py level=selection run) leaves the preset's
    # sensing to the level and runs with its other keys; a sensing value of one's own is refused,
    # naming the value, the checkpoint and the preset's value
    mlp = make_controller({"name": "mappo", "checkpoint": "selection_mappo_paper"}, _scenario())
    assert not getattr(mlp.selector.net, "size_agnostic", False) and mlp.separation == 1.0
    with pytest.raises(ConfigError, match=r"controller\.sensed_targets=4 .*checkpoint=.*selection_mappo_paper\.pt"
                                          r".*allowed null or the preset's 10$"):
        make_controller({"name": "mappo", "checkpoint": "selection_mappo_paper", "sensed_targets": 4}, _scenario())


@pytest.mark.parametrize("overrides", [{}, {"lookahead": 0.25, "herder_separation": 2.0}], ids=["preset", "keys"])
def test_composed_and_bare_name_build_the_same_parameters(compose, overrides: dict) -> None:
    """``controller=mappo`` (and keys over it) through Hydra and the bare name or mapping
    (``compare=[...]``) give the controller the same values, checked on the built object rather
    than on the file."""
    cfg = compose("evaluate", ["controller=mappo"] + [f"controller.{k}={v}" for k, v in overrides.items()])
    composed = make_controller(cfg.controller, _scenario())
    bare = make_controller({"name": "mappo", **overrides} if overrides else "mappo", _scenario())
    want = (overrides.get("herder_separation", 1.0), 5, overrides.get("lookahead"))
    for ctrl in (composed, bare):
        seconds = None if ctrl.lookahead is None else ctrl.lookahead.seconds
        assert (ctrl.separation, ctrl.schedule.decision_steps, seconds) == want
        assert (ctrl.selector.net.sensing.targets, ctrl.selector.net.sensing.herders) == (10, 3)


def test_two_parameter_classes_may_not_share_a_schema_name() -> None:
    @dataclasses.dataclass(frozen=True)
    class LamaParams:
        foo: float = 1.0

    with pytest.raises(ValueError, match=r"schema name 'lama' of shepherd\.controllers\.heuristics\.LamaParams"):
        register_controller("mylama", lambda scenario, params: None, LamaParams)
    assert "mylama" not in CONTROLLERS


def test_the_hierarchy_presets_say_the_same_about_each_shared_key() -> None:
    """Each hierarchy preset comments every key; the shared part of a comment (before a preset's own
    ``| here ...`` reason) is one text, so that a key means the same in every file."""
    hierarchy = [n for n in BUILT_IN if CONTROLLERS[n][1] is HierarchyParams]
    assert set(hierarchy) == {"mappo", "dqn_ps", "mappo_paper", "dqn_ps_paper", "mappo_scratch"}
    texts: dict[str, set[str]] = {}
    for name in hierarchy:
        for key, comment in re.findall(r"^(\w+):[^#\n]*#\s*(.*)$", (PRESETS / f"{name}.yaml").read_text(), re.M):
            shared = comment.split(" | here ")[0]
            texts.setdefault(key, set()).add(shared.replace(f"selection_{name}", "<shipped>"))
    # the checkpoint's comment names each preset's own file; the rest are one text per key
    assert {k: len(v) for k, v in texts.items() if len(v) > 1 and k != "checkpoint"} == {}
