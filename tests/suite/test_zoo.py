"""The generated zoo of docs/controllers.md: which heuristic each policy's training used, read from
records written by hand here (independent of the shipped files), and the shipped files' rows."""

from __future__ import annotations

from shepherd.suite import zoo

RECORDS = {
    "driving_ppo": {"algo": "ppo", "preset": "fast", "heuristic_free": True, "made_by": ["python train.py algo=ppo"]},
    "driving_bc": {"algo": "ppo", "preset": "distilled from P2P polar driving",
                   "made_by": ["python -m shepherd.experiment.imitation --out x.pt"]},
    "driving_herd": {"algo": "apg", "preset": "herd", "made_by": ["python train.py level=herd_driving algo=apg env=training_herd"]},
    "driving_scratch": {"algo": "apg", "preset": "scratch", "heuristic_free": True,
                        "made_by": ["python train.py level=herd_driving algo=apg_scratch"]},
    "selection_fast": {"algo": "mappo", "preset": "fast", "driver": "driving_herd",
                       "made_by": ["python train.py level=selection algo=mappo"]},
    "selection_commit": {"algo": "mappo", "preset": "scratch", "heuristic_free": False, "driver": "driving_herd",
                         "made_by": ["python train.py level=selection algo=mappo_scratch algo.scratch=false"]},
    "selection_free": {"algo": "mappo", "preset": "scratch", "heuristic_free": True, "driver": "driving_scratch",
                       "made_by": ["python train.py level=selection algo=mappo_scratch"]},
}


def test_heuristics_are_read_from_each_record_and_its_driver() -> None:
    h = lambda name: zoo.heuristics(name, RECORDS)
    assert h("driving_ppo") == [] and h("driving_scratch") == [] and h("selection_free") == []
    assert h("driving_bc") == ["distilled from P2P's polar driving"]
    assert h("driving_herd") == ["P2P's choices while it trained in the herd, from driving_herd_bc"]
    assert h("selection_fast") == ["warm start: behaviour cloning of P2P's choices", "over driving_herd"]
    assert h("selection_commit") == ["over driving_herd"]  # a selector from scratch over a driver that is not


def test_every_shipped_policy_has_a_row_with_its_command() -> None:
    records = zoo.load_policies()
    table = zoo.policy_table(records)
    for name in records:
        row = next(line for line in table.splitlines() if line.startswith(f"| `{name}` |"))
        assert "`python " in row, f"{name}: its JSON names no command"
    assert "| `selection_mappo_scratch` | mappo (scratch) | none |" in table


def test_every_preset_has_a_row_naming_its_policies() -> None:
    rows = {line.split(" | ")[0].strip("| `"): line for line in zoo.controller_table().splitlines()[2:]}
    assert rows["p2p"] == ("| `p2p` | P2P: dynamic peer-to-peer target selection with polar driving (Auletta et al. "
                           "2022). | none: a rule | n/a (a rule) |")
    from shepherd.controllers import PRESETS

    assert set(rows) == {p.stem for p in PRESETS.glob("*.yaml")}
    # the driver stored with a hierarchy and the drivers a preset sets count (controller=mappo: its
    # stored driving_herd_velocity and its scaling_driver), and so does the driver a rule-free chooser loads
    assert rows["mappo"].endswith("| `selection_mappo`, `driving_herd_velocity`, `driving_herd_goal` | no |")
    assert rows["random_commit"].endswith("| `driving_herd` | no |")
    assert rows["mappo_scratch"].endswith("| `selection_mappo_scratch`, `driving_herd_velocity_free` | yes |")


def test_a_recorded_recipe_is_in_the_row_and_names_a_committed_script() -> None:
    records = {"selection_fast": {**RECORDS["selection_fast"], "recipe": "bash benchmarks/default_pipeline.sh"}}
    row = zoo.policy_table(records).splitlines()[2]
    assert row.endswith("| `python train.py level=selection algo=mappo`; every layer from scratch: "
                        "`bash benchmarks/default_pipeline.sh` |")
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    for name, record in zoo.load_policies().items():
        if record.get("recipe"):
            script = next(w for w in record["recipe"].split() if w.endswith(".sh"))
            assert (root / script).is_file(), f"{name}: its recipe names {script}, which is not committed"


def test_a_herd_driver_is_validated_under_the_choices_and_physics_its_run_used() -> None:
    """A heuristic-free driver (preset scratch) validates under random committed choices, the others
    under P2P's; a run whose eval env was env=robust says so."""
    from shepherd.suite.zoo import _validated_on

    robust = "train.py level=herd_driving env@eval_env=robust seed=0"
    assert _validated_on("driving_herd_x", {"preset": "scratch", "command": robust}) == \
        "random committed choices over it, N=2, M=5, env=robust"
    assert _validated_on("driving_herd_x", {"preset": "fast", "command": "train.py"}) == "P2P's choices over it, N=2, M=5"
    assert _validated_on("selection_x", {"preset": "scratch"}) == "its hierarchy, N=2, M=5"
