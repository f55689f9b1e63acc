"""The config reference, docs/reference.md: every key of ``train.py``, ``evaluate.py`` and ``reproduce.py``.

Generated from the code so that it cannot drift. Keys and defaults: the Hydra schemas
(:mod:`shepherd.config`, each registered algorithm's and controller's dataclass) and conf/*.yaml.
Unit / meaning: the comment on (or just above) each field's line, in the class that sets the default
and in its shared bases; else a ``# key: text`` comment on a constant, the YAML comment, or the
docstring's ``field``: text. Allowed: the range checks, read with :mod:`ast`: each ``_check(ok, key,
value, allowed)`` and ``raise ConfigError("KEY=... is out of range|unknown: allowed ...")`` in
:data:`RANGE_SOURCES` and the same-module functions they call, evaluated at the defaults.

    python -m shepherd.suite.reference            # write docs/reference.md
    python -m shepherd.suite.reference --check    # exit 1 if docs/reference.md differs
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import io
import re
import sys
import textwrap
import tokenize
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from shepherd import config
from shepherd.algorithms import ALGORITHMS
from shepherd.controllers import CONTROLLERS, PRESETS, preset
from shepherd.experiment import builders
from shepherd.experiment.hydra_setup import OneLineParser
from shepherd.physics import dynamics
from shepherd.suite import job

REPO = Path(__file__).resolve().parents[2]
CONF, PAGE = REPO / "conf", REPO / "docs" / "reference.md"
Row = tuple[str, str, str, str]  # key, default, unit / meaning, allowed
HEADER: Row = ("key", "default", "unit / meaning", "allowed")
MESSAGE = re.compile(r"^(?P<key>[A-Za-z_][\w.]*)\b.*? is (?:out of range|unknown): allowed (?P<allowed>.*)$", re.DOTALL)
KEYED = re.compile(r"#\s*(?P<key>(?:env|level)\.[\w.]+):\s*(?P<text>.+)$")  # CONTACT_LAWS = ...  # env.x: text
DOC = re.compile(r"``(?P<key>\w+)``: (?P<text>.+?)(?=;\s``\w+``:|\.\s|\.?$)")
INTRO = ("Every key that `train.py`, `evaluate.py` and `reproduce.py` take on the command line (`key=value`), "
         "generated from the code by `python -m shepherd.suite.reference` (shepherd/suite/reference.py); `--check` "
         "fails when this page differs. *default*: the schema's dataclass (shepherd/config.py, shepherd/algorithms, "
         "shepherd/controllers) or conf/*.yaml; *unit / meaning*: the comment on the field; *allowed*: the range "
         "checks (shepherd/config.py, shepherd/experiment/builders.py, shepherd/suite/job.py), with the numbers of "
         "the defaults where a range depends on another key, and `if ...` where a check applies only under a "
         "condition. A blank cell: no comment, or no check.")
# program -> (function, its arguments bound to defaults); a check's message is evaluated with them
RANGE_SOURCES: dict[str, list[tuple[Callable, dict[str, Any]]]] = {
    "scenario": [(config.validate_scenario, {"level": config.LevelConfig(), "env": config.EnvConfig()})],
    "evaluate": [(config.validate_evaluation, {"cfg": OmegaConf.structured(config.EvaluateConfig)})],
    "train": [(config.validate_training, {"cfg": OmegaConf.structured(config.TrainConfig)})],
    "algo": [(builders.algo_config, {})],
    "reproduce": [(job.check, {})]}


def _comments(source: str) -> dict[int, tuple[str, bool]]:
    """Line number -> (comment text, whether the comment is alone on its line)."""
    return {t.start[0]: (t.string.lstrip("#").strip(), not t.line[:t.start[1]].strip())
            for t in tokenize.generate_tokens(io.StringIO(source).readline) if t.type == tokenize.COMMENT}


def _comment_at(comments: dict[int, tuple[str, bool]], first: int, last: int) -> str:
    """The trailing comment on lines ``first..last``, else the block of comment lines just above ``first``."""
    inline = [comments[n][0] for n in range(first, last + 1) if n in comments and not comments[n][1]]
    above, n = [], first - 1
    while not inline and n in comments and comments[n][1]:
        above, n = [comments[n][0]] + above, n - 1
    return " ".join(inline or above)


def _borrowed(value: ast.expr | None, module: Any) -> str:
    """For a default ``X.attr`` (or ``field(default=X.attr)``) of a dataclass ``X``: that field's comment."""
    if isinstance(value, ast.Call) and value.keywords and value.keywords[0].arg == "default":
        value = value.keywords[0].value
    if isinstance(value, ast.Attribute) and isinstance(value.value, ast.Name):
        obj = getattr(module, value.value.id, None)
        if dataclasses.is_dataclass(cls := obj if isinstance(obj, type) else type(obj)):
            return field_comments(cls).get(value.attr, "")
    return ""


def _own_comments(cls: type) -> dict[str, str]:
    """Field -> comment, for the fields ``cls``'s own body defines; for a schema made by
    ``config._derived``, the fields of the class it copies and its ``extra`` ones."""
    module = sys.modules[cls.__module__]
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):  # made by make_dataclass: find `Name = _derived("Name", Source, ..., extra=[...])`
        source = inspect.getsource(module)
        comments, out = _comments(source), {}
        for node in ast.walk(ast.parse(source)):
            if (isinstance(node, ast.Assign) and getattr(node.targets[0], "id", None) == cls.__name__
                    and isinstance(node.value, ast.Call) and len(node.value.args) > 1):
                out = dict(field_comments(getattr(module, node.value.args[1].id)))
                for item in (e for k in node.value.keywords if k.arg == "extra" for e in k.value.elts):
                    out[item.elts[0].value] = (_comment_at(comments, item.lineno, item.end_lineno)
                                               or _borrowed(item.elts[2], module))
        return out
    comments = _comments(source)
    return {node.target.id: _comment_at(comments, node.lineno, node.end_lineno) or _borrowed(node.value, module)
            for node in ast.parse(source).body[0].body if isinstance(node, ast.AnnAssign)}


def field_comments(cls: type, concrete: tuple[type, ...] = ()) -> dict[str, str]:
    """Field -> the comment of the class that sets its default, after those of the bases that declare it
    (``concrete`` bases, themselves registered configs, left out); with none, the nearest base's, then
    the docstring's ``field``: text."""
    chain = [(k, _own_comments(k)) for k in cls.__mro__[:-1]]  # most derived first
    docs = {m["key"]: m["text"] for k in reversed(cls.__mro__)
            for m in DOC.finditer(" ".join((k.__doc__ or "").split()))}
    out = {}
    for name in dict.fromkeys(n for _, own in reversed(chain) for n in own):
        owner = next(i for i, (_, own) in enumerate(chain) if name in own)
        texts = [own[name] for k, own in reversed(chain[owner + 1:]) if own.get(name) and k not in concrete]
        texts = list(dict.fromkeys(texts + [chain[owner][1][name]] if chain[owner][1][name] else texts))
        nearest = next((own[name] for _, own in chain if own.get(name)), docs.get(name, ""))
        out[name] = "; ".join(texts) or nearest
    return out


def _keyed_comments() -> dict[str, str]:
    found = (KEYED.search(line) for m in (config, dynamics) for line in inspect.getsource(m).splitlines())
    return {m["key"]: m["text"] for m in found if m}


_NONE = object()


def _eval(node: ast.expr | ast.stmt, ns: dict[str, Any], default: Any) -> Any:
    """``node``'s value in ``ns`` (a statement runs in it), or ``default`` where that fails."""
    statement = isinstance(node, ast.stmt)
    tree = ast.fix_missing_locations(ast.Module([node], []) if statement else ast.Expression(node))
    try:  # eval runs a statement's code object too
        return eval(compile(tree, "<reference>", "exec" if statement else "eval"), ns)
    except Exception:  # noqa: BLE001  (anything that does not evaluate at the defaults)
        return default


def _text(node: ast.expr, ns: dict[str, Any]) -> str:
    """A str, f-string or sum of them evaluated in ``ns``; an f-string part it cannot evaluate is ``{its source}``."""
    if (value := _eval(node, ns, _NONE)) is not _NONE:
        return str(value)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _text(node.left, ns) + _text(node.right, ns)
    if isinstance(node, ast.JoinedStr) and len(node.values) > 1:
        return "".join(_text(ast.JoinedStr([v]), ns) for v in node.values)
    return "{" + ast.unparse(node.values[0].value) + "}" if isinstance(node, ast.JoinedStr) else ""


def _walk(body: list[ast.stmt], ns: dict[str, Any], found: dict[str, list[str]], depth: int, when: str = "") -> None:
    """Record the range checks in ``body``: assignments run in ``ns``, loops over known values unroll, a
    ``_check`` under an ``if`` false at the defaults is prefixed with it (``when``)."""
    for stmt in body:
        if isinstance(stmt, ast.Assign):
            _eval(stmt, ns, None)
        elif isinstance(stmt, ast.For):
            for value in _eval(stmt.iter, ns, [_NONE]):
                if value is not _NONE and isinstance(stmt.target, ast.Name):
                    ns[stmt.target.id] = value
                _walk(stmt.body, ns, found, depth, when)
        elif isinstance(stmt, ast.If):
            off = not _eval(stmt.test, ns, True)
            _walk(stmt.body, ns, found, depth, f"if `{ast.unparse(stmt.test)}`: " if off else when)
            _walk(stmt.orelse, ns, found, depth, when)
        elif isinstance(stmt, ast.Try):
            _walk(stmt.body + [s for h in stmt.handlers for s in h.body], ns, found, depth, when)
        elif isinstance(stmt, ast.Raise) and isinstance(exc := stmt.exc, ast.Call) and exc.args:
            if getattr(exc.func, "id", "") == "ConfigError" and (m := MESSAGE.match(_text(exc.args[0], ns))):
                found.setdefault(m["key"], []).append(m["allowed"])
        elif isinstance(stmt, ast.Expr) and isinstance(call := stmt.value, ast.Call) and hasattr(call.func, "id"):
            if call.func.id == "_check" and "{" not in (key := _text(call.args[1], ns)):
                found.setdefault(key, []).append(when + _text(call.args[3], ns))
            elif inspect.isfunction(f := ns.get(call.func.id)) and f.__module__ == ns["__name__"] and depth < 3:
                pairs = [*zip(inspect.signature(f).parameters, call.args), *((k.arg, k.value) for k in call.keywords)]
                args = {name: v for name, arg in pairs if (v := _eval(arg, ns, _NONE)) is not _NONE}
                _walk_function(f, args, found, depth + 1)


def _walk_function(f: Callable, args: dict[str, Any], found: dict[str, list[str]], depth: int = 0) -> None:
    defaults = {k: p.default for k, p in inspect.signature(f).parameters.items() if p.default is not p.empty}
    _walk(ast.parse(textwrap.dedent(inspect.getsource(f))).body[0].body, {**f.__globals__, **defaults, **args},
          found, depth)


def ranges(program: str | list[tuple[Callable, dict[str, Any]]]) -> dict[str, str]:
    """Key -> allowed range (distinct ones joined), from the checks of :data:`RANGE_SOURCES` ``[program]``
    or of the given ``(function, arguments)`` pairs."""
    found: dict[str, list[str]] = {}
    for f, args in RANGE_SOURCES[program] if isinstance(program, str) else program:
        _walk_function(f, args, found)
    return {key: "; ".join(dict.fromkeys(texts)) for key, texts in found.items()}


def yaml_comments(path: Path) -> dict[str, str]:
    """Dotted key -> the comment on its line in a YAML file, with the comment-only lines aligned under it."""
    out, stack, last = {}, [], (None, -1)
    for line in path.read_text().splitlines():
        if m := re.match(r"^(\s*)([\w@/]+):(.*)$", line):
            stack = [(i, k) for i, k in stack if i < len(m[1])] + [(len(m[1]), m[2])]
            col, key = line.find(" #", len(m[1]) + len(m[2])), ".".join(k for _, k in stack)
            last = (key, col + 1) if col >= 0 else (None, -1)
            if col >= 0:
                out[key] = line[col + 2:].strip()
        elif last[0] and line.find("#") == last[1] and not line[:last[1]].strip():
            out[last[0]] += " " + line[last[1] + 1:].strip()
        else:
            last = (None, -1)
    return out


def fmt(value: Any) -> str:
    """A value as it is written on the command line (YAML flow style)."""
    text = yaml.safe_dump(list(value) if isinstance(value, tuple) else value, default_flow_style=True,
                          sort_keys=False, width=float("inf"))
    return text.strip().removesuffix("...").strip()


def _flat(node: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(node, dict):
        return {prefix.rstrip("."): node}
    return {k: v for key, sub in node.items() for k, v in _flat(sub, f"{prefix}{key}.").items()}


def _yaml(name: str) -> dict[str, Any]:
    return _flat(OmegaConf.to_container(OmegaConf.load(CONF / f"{name}.yaml"), resolve=False))


def rows(cls: type, prefix: str, allowed: dict[str, str], yaml: dict[str, Any] | None = None,
         notes: dict[str, str] | None = None, skip: tuple[str, ...] = (), concrete: tuple[type, ...] = ()) -> list[Row]:
    """One row per field of dataclass ``cls`` but nested dataclasses and ``skip``: ``yaml`` values override
    the defaults, ``notes`` (YAML comments) stand in for a missing comment."""
    comments, keyed, yaml, notes, out = field_comments(cls, concrete), _keyed_comments(), yaml or {}, notes or {}, []
    for f in dataclasses.fields(cls):
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default
        if f.name not in skip and not dataclasses.is_dataclass(default):
            key = prefix + f.name
            meaning = (comments.get(f.name) or notes.get(key) or keyed.get(key, "")).replace("``", "`")
            out.append((key, fmt(yaml.get(key, default)), meaning, allowed.get(key, "")))
    return out


def table(items: list[tuple[str, ...]], header: tuple[str, ...] = HEADER, code: int = 2) -> str:
    """A Markdown table, the first ``code`` columns in backticks (where not blank)."""
    def cell(i: int, c: str) -> str:  # no raw HTML outside `code`: <name> would vanish
        if i < code and c:
            return f"`{c}`"
        parts = c.replace("|", "\\|").split("`")
        return "`".join(p if j % 2 else re.sub(r"<(?=[A-Za-z/])", "&lt;", p) for j, p in enumerate(parts))

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(cell(i, c) for i, c in enumerate(r)) + " |" for r in items])


def groups(program: str, meanings: dict[str, str], conf: Path = CONF) -> list[Row]:
    """The config groups of ``conf``/``program``.yaml's defaults list (``key=<option>``), with their options."""
    store = ConfigStore.instance().repo
    found = (re.match(r"^\s*-\s*([\w/]+)(?:@(\w+))?:\s*(\S+)\s*(?:#\s*(.*))?$", line)
             for line in (conf / f"{program}.yaml").read_text().splitlines())
    return [(m[2] or m[1], m[3], meanings.get(m[2] or m[1]) or m[4] or "", "one of " + str(sorted(
        {n.removesuffix(".yaml") for n in store.get(m[1], {})} | {p.stem for p in (conf / m[1]).glob("*.yaml")})))
        for m in found if m]


def _composed(path: Path) -> dict[str, Any]:
    """conf/<group>/<option>.yaml with its same-group defaults merged in, at its package."""
    raw, merged = OmegaConf.to_container(OmegaConf.load(path), resolve=False), {}
    for parent in (d for d in raw.pop("defaults", []) if isinstance(d, str) and d != "_self_"):
        merged.update(_composed(path.with_name(f"{parent}.yaml")))
    package = "" if path.read_text().startswith("# @package _global_") else f"{path.parent.name}."
    return {**merged, **_flat(raw, package)}


def option_table(group: str) -> str:
    """Which conf/``group``/*.yaml sets which key to what (blank: the schema's default)."""
    options = {p.stem: _composed(p) for p in sorted((CONF / group).glob("*.yaml"))}
    keys = dict.fromkeys(k for values in options.values() for k in values)
    return table([(k, *[fmt(v[k]) if k in v else "" for v in options.values()]) for k in keys],
                 ("key", *(f"{group}={o}" for o in options)), code=1)


def render() -> str:
    """The Markdown of docs/reference.md."""
    c, env, group_header = config, ranges("scenario"), ("key", "default", "meaning", "allowed")
    out = ["# Config reference", "", "<!-- generated by python -m shepherd.suite.reference: do not edit -->", "",
           INTRO, "",
           "## `env.*`: physics, goal, perturbation, targets, start geometry", "",
           "`train.py` has the same keys under `eval_env.*` (its validation physics).", ""]
    for title, cls, prefix in (("Physics", c.PhysicsConfig, "env.physics."), ("Goal", c.GoalConfig, "env.goal."),
                               ("Perturbation", c.PerturbationConfig, "env.perturbation."),
                               ("Targets", c.TargetsConfig, "env.targets."), ("Start geometry", c.EnvConfig, "env.")):
        out += [f"### {title}", "", table(rows(cls, prefix, env)), ""]
    out += ["### Options `env=<name>` (conf/env)", "", option_table("env"), "",
            "## `level.*`", "", table(rows(c.LevelConfig, "level.", env)), "",
            "### Options `level=<name>` (conf/level)", "", option_table("level"), ""]
    for program, cls, skip, extra in (("evaluate", c.EvaluateConfig, ("controller", "baseline"), []),
                                      ("train", c.TrainConfig, ("algo", "logger"), [c.ValidationConfig])):
        values, notes, allowed = _yaml(program), yaml_comments(CONF / f"{program}.yaml"), ranges(program)
        out += [f"## `{program}.py` run keys" + (" and `validation.*`" if extra else ""), "",
                table(groups(program, field_comments(cls)), group_header), "",
                table(rows(cls, "", allowed, values, notes, skip)
                      + [r for k in extra for r in rows(k, "validation.", allowed, values, notes)]), ""]
    out += ["## `algo.*`", "", ("`train.py algo=<name>`: one table per registered algorithm; conf/algo/*.yaml are "
                                 "presets over them."), ""]
    presets = {p.stem: OmegaConf.load(p).get("defaults", []) for p in sorted((CONF / "algo").glob("*.yaml"))}
    concrete = tuple(a.config_class for a in ALGORITHMS.values())
    for name in sorted(ALGORITHMS):
        over = ", ".join(f"`{k}`" for k, parents in presets.items() if name in parents)
        out += [f"### `algo={name}` ({ALGORITHMS[name].family})", ""] + [f"Presets over it: {over}.", ""] * bool(over)
        out += [table(rows(ALGORITHMS[name].config_class, "algo.", ranges("algo"), concrete=concrete)), ""]
    out += ["## `controller.*`", "", ("`evaluate.py controller=<name>`: one table per registered controller, its "
                                       "values and comments from its preset `conf/controller/<name>.yaml`; "
                                       "`baseline=<name>` takes the same keys as `baseline.*`."), ""]
    for name in sorted(CONTROLLERS):
        path = PRESETS / f"{name}.yaml"
        values = {f"controller.{k}": v for k, v in preset(name).items()}
        notes = yaml_comments(path) if path.is_file() else {}
        # the preset's comment says why this value; the dataclass's is the fallback
        found = [(k, d, notes.get(k.removeprefix("controller."), m), a)
                 for k, d, m, a in rows(CONTROLLERS[name][1], "controller.", {}, values)]
        out += [f"### `controller={name}`", "", table(found), ""]
    # reproduce.py's own config directory: conf/controller is not on its search path, so controller= is its key
    suite = CONF / "suite"
    values = _flat(OmegaConf.to_container(OmegaConf.load(suite / "reproduce.yaml"), resolve=False))
    notes, allowed = yaml_comments(suite / "reproduce.yaml"), ranges("reproduce")
    keys = [k for k in values if not k.startswith(("hydra.", "defaults"))]
    out += ["## `reproduce.py` keys", "", table(groups("reproduce", {}, suite), group_header), "",
            table([(k, fmt(values[k]), notes.get(k, ""), allowed.get(k, "")) for k in keys]), ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Write docs/reference.md; with ``--check``, write nothing and return 1 if it differs."""
    parser = OneLineParser(prog="python -m shepherd.suite.reference", description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/reference.md differs from render()")
    args, text = parser.parse_args(argv), render()
    if args.check:
        same = PAGE.exists() and PAGE.read_text() == text
        print(f"docs/reference.md is {'up to date' if same else 'out of date: python -m shepherd.suite.reference'}")
        return 0 if same else 1
    PAGE.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
