"""The controller and policy zoo of docs/controllers.md, generated from ``conf/controller/*.yaml``
and ``shepherd/pretrained/*.json`` (rendered by ``python reproduce.py render``, like the results).

Each shipped policy's row says what it is, the command that made it (and, where its record has a
``recipe``, the one command that trains it and every policy under it from scratch), which
heuristic (if any) its training used, and its validation figures from its own JSON. Which
heuristic is read from the record: ``heuristic_free: true`` means none anywhere in its training;
otherwise a P2P warm start (``warm_start``, or a fast-preset selector, whose default is one), a
driver distilled from P2P's polar driving, P2P's choices while a driver trains in the herd
(``algo=apg``), and the driver it was trained over, which carries its own.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from shepherd.policy_io import PRETRAINED


def load_policies(directory: Path = PRETRAINED) -> dict[str, dict[str, Any]]:
    """Every shipped policy's JSON record, by name."""
    return {p.stem: json.loads(p.read_text()) for p in sorted(directory.glob("*.json"))}


def _command(record: dict[str, Any]) -> str:
    """The commands of the recipe that made a policy, in order, less the export to shepherd/pretrained."""
    made = record.get("made_by") or [record.get("training_command") or record.get("command") or ""]
    made = made if isinstance(made, list) else [str(made)]
    steps = [c if c.startswith("python") else f"python {c}" for c in made if "shepherd.experiment.export" not in c]
    return "`, then `".join(steps or made[:1])


def heuristics(name: str, records: dict[str, dict[str, Any]], seen: frozenset = frozenset()) -> list[str]:
    """What of a heuristic went into training policy ``name`` (empty: nothing)."""
    record = records.get(name, {})
    if record.get("heuristic_free") is True or name in seen:
        return []
    out, command = [], _command(record)
    if str(record.get("preset", "")).startswith("distilled"):
        out.append("distilled from P2P's polar driving")
    if "warm_start" in record or (name.startswith("selection_") and record.get("preset") == "fast"):
        out.append("warm start: behaviour cloning of P2P's choices")
    if re.search(r"algo=apg(\s|$)", command):  # from algo.init_actor, APG's default when the command names none
        init = re.search(r"algo\.init_actor=(\S+)", command)
        out.append(f"P2P's choices while it trained in the herd, from {init.group(1) if init else 'driving_herd_bc'}")
    driver = record.get("driver")
    if driver and heuristics(driver, records, seen | {name}):
        out.append(f"over {driver}")
    return out


def _validation(name: str, record: dict[str, Any]) -> str:
    v = record.get("validation") or record.get("validation_p2p_selection_n2_m5") or {}
    if not v:
        return "–"
    text = _figures(v)
    robust = record.get("validation_robust")
    return f"{text}; under env=robust {_figures(robust)}" if robust else text


def _figures(v: dict[str, Any]) -> str:
    """``success of episodes, t* median, d_f median`` of one validation record."""
    parts = [f"{100 * v['success_rate']:.1f}% of {v['episodes']}"]
    t = (v.get("settling_time") or {}).get("median")
    if t is not None:
        parts.append(f"t* {t:.2f} s")
    d = (v.get("path_length_final") or {}).get("median")
    if d is not None:
        parts.append(f"d_f {d:.1f} m")
    return ", ".join(parts)


def _validated_on(name: str, record: dict[str, Any]) -> str:
    """What a policy's validation ran: its own hierarchy, or a herd driver under P2P's choices or
    (a heuristic-free run's, preset scratch) random committed ones, on the physics it names."""
    if name.startswith("selection_"):
        return "its hierarchy, N=2, M=5"
    if name.startswith("driving_herd"):
        chooser = "random committed choices" if record.get("preset") == "scratch" else "P2P's choices"
        physics = ", env=robust" if "env@eval_env=robust" in str(record.get("command", "")) else ""
        return f"{chooser} over it, N=2, M=5{physics}"
    return "level=driving"


def policy_table(records: dict[str, dict[str, Any]] | None = None) -> str:
    """One row per shipped policy file."""
    records = load_policies() if records is None else records
    lines = ["| policy | algorithm | heuristics in training | validation (validated on) | made by |", "|---|---|---|---|---|"]
    for name, r in records.items():
        used = heuristics(name, records)
        algo = f"{r.get('algo', '?')} ({r.get('preset', '?')})"
        made = f"`{_command(r)}`" + (f"; every layer from scratch: `{r['recipe']}`" if r.get("recipe") else "")
        lines.append(f"| `{name}` | {algo} | {'; '.join(used) or 'none'} | {_validation(name, r)} "
                     f"({_validated_on(name, r)}) | {made} |")
    return "\n".join(lines)


def _summary(path: Path) -> str:
    """The first sentence of a preset's header comment (up to a full stop before a capital)."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line[1:].strip())
    return re.split(r"(?<=\.)\s+(?=[A-Z])", " ".join(lines), maxsplit=1)[0]


def loaded_policies(name: str, records: dict[str, dict[str, Any]] | None = None, own: str | None = None
                    ) -> list[str]:
    """The policies controller ``name``'s preset loads: its own (a selector or a driver; ``own``, a
    shipped name or a path, replaces the preset's), the driver a shipped hierarchy file stores (its
    record's ``driver``) unless the preset's ``driver`` replaces it, then ``scaling_driver`` (at the
    scaling levels)."""
    from shepherd.controllers import CONTROLLERS, preset

    records = load_policies() if records is None else records
    values = preset(name)
    own = own or values.get("checkpoint") or getattr(CONTROLLERS[name][0], "shipped", None)
    stored = (records.get(own) or {}).get("driver") if own else None
    drivers = [values.get("driver") or stored, values.get("scaling_driver")]
    return list(dict.fromkeys(p for p in [own, *drivers] if p))


def controller_table() -> str:
    """One row per controller with a preset: what it is, the policies it loads, and whether any of
    them had a heuristic in its training (a rule with no policy is a heuristic itself)."""
    from shepherd.controllers import CONTROLLERS, PRESETS

    records = load_policies()
    lines = ["| controller | what it is | policies it loads | heuristic-free |", "|---|---|---|---|"]
    for name in sorted(CONTROLLERS):
        path = PRESETS / f"{name}.yaml"
        if not path.is_file():
            continue
        policies = loaded_policies(name, records)
        if not policies:
            loads, free = "none: a rule", "n/a (a rule)"
        else:
            loads = ", ".join(f"`{p}`" for p in policies)
            free = "yes" if not any(heuristics(p, records) for p in policies) else "no"
        lines.append(f"| `{name}` | {_summary(path)} | {loads} | {free} |")
    return "\n".join(lines)
