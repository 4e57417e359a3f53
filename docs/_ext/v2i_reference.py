"""Reference tables generated from the code when the docs are built.

Directives for reStructuredText pages:

``.. v2i-params::``
    One section per attrs class of the package whose fields are checked
    (every ``attrs.field`` with a validator: the parameter classes of the
    protocol, the controllers, the backends, the scenarios, the runs), each
    with a table of its fields: default, unit, rule and meaning. The unit and
    meaning come from the class docstring's ``Attributes`` or ``Parameters``
    section (numpy style, "unit, meaning"), or from the field's ``# unit``
    comment; the rule comes from the validator (its docstring, or the bound it
    closes over); rules between fields are the messages of
    ``__attrs_post_init__``. A new class or field appears without an edit.

``.. v2i-errors::``
    The exception hierarchy of :mod:`v2i.errors` as a nested list, with the
    built-in each error also derives from and its docstring.

``.. v2i-inputs::``
    Every validated input with its rule and its message: the inputs declared
    in :data:`v2i.rules.RULES` (the resolver's arguments, the faults, the
    experiment file, the CLI's syntax), every validated field of the checked
    attrs classes, and every typed option of the CLI. Each message is the one
    the code raises, obtained by calling the check with a value that breaks
    it (for a field, the first of a few usual bad values its validator
    refuses), never written by hand.

``.. v2i-indicators::``
    Every field of :class:`v2i.result.Result` with its unit and definition,
    read from :data:`v2i.result.INDICATORS`, and what each registered
    traffic backend, comm backend and protocol produced for it in one short
    probe run each (:data:`PROBE`), run while the page is built: null
    values, the counters of the ``*_extra`` fields, and a table of the
    values themselves.

Options of ``v2i-params``: ``:package:`` (default ``v2i``) and ``:exclude:``
(comma-separated module prefixes, default ``v2i.testing``).
"""

from __future__ import annotations

import importlib
import inspect
import math
import pkgutil
import re
import textwrap
from typing import Any

import attrs
from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

logger = logging.getLogger(__name__)

# A unit at the start of a description, before its first comma ("s, period of ...").
_UNIT = re.compile(r"^([A-Za-z%µ°]{1,4}(?:[/·*^][A-Za-z0-9²³^µ]+)*(?:\^?[0-9²³])?), ")
_FIELD_HEAD = re.compile(r"^(\*{0,2}[A-Za-z_][\w, *]*?)\s*(?::\s*(.*))?$")
_SECTION = re.compile(r"^(Attributes|Parameters|Other Parameters)\s*$")
_MUST = re.compile(r"""ConfigError\(\s*f?(["'])(.*?)\1""", re.S)


def walk_modules(package: str, exclude: tuple[str, ...]) -> list[Any]:
    """Import every module of ``package`` (a failed import is a build warning)."""
    root = importlib.import_module(package)
    mods = [root]
    for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
        if info.name.startswith(exclude) or info.name.rsplit(".", 1)[-1].startswith("_"):
            continue
        try:
            mods.append(importlib.import_module(info.name))
        except Exception as e:  # noqa: BLE001 - reported, the build fails with -W
            logger.warning("v2i-params: cannot import %s: %s", info.name, e)
    return mods


def checked_classes(modules) -> list[type]:
    """attrs classes defined in ``modules`` with at least one validated field."""
    seen: dict[str, type] = {}
    for mod in modules:
        for _, obj in vars(mod).items():
            if not (inspect.isclass(obj) and attrs.has(obj) and obj.__module__ == mod.__name__):
                continue
            if any(f.validator is not None for f in attrs.fields(obj)):
                seen[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return [seen[k] for k in sorted(seen)]


def docstring_fields(cls: type) -> dict[str, str]:
    """Field name -> description from the class docstring's numpy sections."""
    doc = inspect.cleandoc(cls.__doc__ or "")
    out: dict[str, str] = {}
    lines = doc.splitlines()
    i, in_section = 0, False
    current: list[str] | None = None
    names: list[str] = []

    def flush() -> None:
        if current is not None:
            text = " ".join(s.strip() for s in current if s.strip())
            for n in names:
                out.setdefault(n, text)

    while i < len(lines):
        line = lines[i]
        if _SECTION.match(line) and i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}:
            flush()
            current, names, in_section = None, [], True
            i += 2
            continue
        if in_section and line and not line.startswith(" "):
            if i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"} and lines[i + 1].strip():
                flush()
                current, names, in_section = None, [], False
                i += 2
                continue
            m = _FIELD_HEAD.match(line)
            if m:
                flush()
                names = [n.strip().lstrip("*") for n in m.group(1).split(",") if n.strip()]
                current = []
        elif in_section and current is not None:
            current.append(line)
        i += 1
    flush()
    return out


def source_units(cls: type) -> dict[str, str]:
    """Field name -> the ``# unit`` comment on its line in the class body."""
    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    out = {}
    for m in re.finditer(r"^\s+(\w+)\s*:[^\n]*?attrs\.field\([^\n]*\)\s*#\s*([^\n]+)$", src, re.M):
        unit = m.group(2).strip()
        if len(unit) <= 12 and " " not in unit:
            out[m.group(1)] = unit
    return out


def _fmt(value: Any) -> str:
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(value)


def default_text(field: attrs.Attribute) -> str:
    d = field.default
    if d is attrs.NOTHING:
        return "(required)"
    if isinstance(d, attrs.Factory):  # type: ignore[arg-type]
        f = d.factory
        name = getattr(f, "__qualname__", None) or repr(f)
        if name == "<lambda>" or d.takes_self:
            return "(computed)"
        try:
            return _fmt(f())
        except Exception:  # noqa: BLE001 - a factory needing arguments
            return f"{name}()"
    return _fmt(d)


def _messages(fn) -> list[str]:
    """The ConfigError messages raised in ``fn``'s source, placeholders kept."""
    try:
        src = inspect.getsource(fn)
    except (OSError, TypeError):
        return []
    msgs = []
    for m in _MUST.finditer(src):
        text = re.sub(r"\s+", " ", m.group(2))
        text = re.sub(r"^(?:\{(?:attr\.name|name)\}|\w+) (?=must )", "", text)  # the subject is the field
        text = re.sub(r"\{([^{}!:]+)(?:![a-z])?(?::[^{}]*)?\}", r"\1", text)
        text = text.split(", got ")[0]
        msgs.append(text.strip())
    return msgs


def rule_text(validator) -> str:
    """A short statement of what ``validator`` accepts."""
    if validator is None:
        return ""
    inner = getattr(validator, "_validators", None)  # attrs.validators.and_
    if inner is not None:
        return "; ".join(filter(None, (rule_text(x) for x in inner)))
    if type(validator).__name__ == "_OptionalValidator":
        return f"None, or {rule_text(validator.validator)}"
    if type(validator).__name__ == "_InstanceOfValidator":
        t = validator.type
        names = ", ".join(x.__name__ for x in t) if isinstance(t, tuple) else t.__name__
        return f"an instance of {names}"
    if type(validator).__name__ == "_InValidator":
        return "one of " + ", ".join(map(repr, validator.options))
    fn = validator
    qual = getattr(fn, "__qualname__", "")
    if "<locals>" in qual:  # a validator factory's closure: state the bound
        outer = qual.split(".<locals>")[0]
        env = inspect.getclosurevars(fn).nonlocals
        if "choices" in env:
            return "one of " + ", ".join(f"``{c}``" for c in env["choices"])
        if "bound" in env:
            op = {"greater_than": ">", "less_than": "<", "at_least": ">=", "at_most": "<="}.get(outer, outer)
            return f"{op} {env['bound']:g}"
        doc = inspect.getdoc(getattr(inspect.getmodule(fn), outer, None))
        if doc:
            return doc.splitlines()[0].rstrip(".")
    doc = inspect.getdoc(fn)
    if doc and getattr(fn, "__module__", "").endswith("validate"):
        return doc.splitlines()[0].rstrip(".")
    if doc:
        return doc.splitlines()[0].rstrip(".")
    # a validator method: the checks it calls (their docstrings) and the messages it raises
    parts = [d for d in map(rule_text, _called(fn)) if d and not d.startswith("checked by")] + _messages(fn)
    if parts:
        rule = "; ".join(dict.fromkeys(parts))
        try:
            optional = "is not None" in inspect.getsource(fn) or "is None" in inspect.getsource(fn)
        except (OSError, TypeError):
            optional = False
        return f"None, or {rule[:1].lower()}{rule[1:]}" if optional else rule
    return f"checked by ``{qual or fn!r}``"


def _called(fn) -> list[Any]:
    """The v2i functions ``fn`` calls by name (``v.finite(...)``, ``check_rate(...)``)."""
    try:
        src = inspect.getsource(fn)
    except (OSError, TypeError):
        return []
    found = []
    owner = fn.__globals__.get(fn.__qualname__.split(".")[0])  # the class of a validator method
    for m in re.finditer(r"\b([A-Za-z_][\w.]*)\(", src.split(":", 1)[-1]):
        obj: Any = fn.__globals__
        for k, part in enumerate(m.group(1).split(".")):
            if k == 0:
                obj = owner if part == "self" else obj.get(part)
            else:
                obj = getattr(obj, part, None)
            if obj is None:
                break
        if inspect.isfunction(obj) and obj.__module__.startswith("v2i") and obj is not fn:
            found.append(obj)
    return found


def _called_doc(fn) -> str:
    doc = inspect.getdoc(fn)
    return doc.splitlines()[0].rstrip(".") if doc else ""


def _cell(text: str) -> list[str]:
    text = text.replace("|", r"\|") if text else ""
    return textwrap.wrap(text, 10_000) or [""]


def class_rst(cls: type) -> list[str]:
    """reStructuredText of one class: a title, a link to its API entry, the table."""
    path = f"{cls.__module__}.{cls.__qualname__}"
    title = f"``{cls.__qualname__}``"
    first = (inspect.getdoc(cls) or "").split("\n\n")[0].replace("\n", " ")
    described = docstring_fields(cls)
    units = source_units(cls)
    out = [title, "-" * (len(title) + 4), "", f":class:`{path}` (module :mod:`{cls.__module__}`). {first}", ""]
    out += [
        ".. list-table::",
        "   :header-rows: 1",
        "   :widths: 20 14 26 40",
        "",
        "   * - parameter",
        "     - default",
        "     - rule",
        "     - meaning",
    ]
    for f in attrs.fields(cls):
        if not f.init or f.name.startswith("_"):
            continue
        desc = described.get(f.name, "")
        unit = ""
        m = _UNIT.match(desc)
        if m:
            unit, desc = m.group(1), desc[m.end() :]
            desc = desc[:1].upper() + desc[1:]
        unit = unit or units.get(f.name, "")
        default = f"``{default_text(f)}``" + (f" {unit}" if unit else "")
        out += [f"   * - ``{f.name}``", f"     - {default}", f"     - {rule_text(f.validator)}", f"     - {desc}"]
    out.append("")
    post = getattr(cls, "__attrs_post_init__", None)
    msgs = _messages(post) if post is not None and post.__qualname__.startswith(cls.__qualname__) else []
    if msgs:
        out += ["Rules between fields (checked at construction):", ""]
        out += [f"* {m}" for m in msgs]
        out.append("")
    return out


class ParamsDirective(SphinxDirective):
    has_content = False
    option_spec = {"package": directives.unchanged, "exclude": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        package = self.options.get("package", "v2i")
        exclude = tuple(x.strip() for x in self.options.get("exclude", "v2i.testing").split(",") if x.strip())
        modules = walk_modules(package, exclude)
        for mod in modules:
            if getattr(mod, "__file__", None):
                self.env.note_dependency(mod.__file__)
        lines: list[str] = []
        by_module: dict[str, list[type]] = {}
        for cls in checked_classes(modules):
            by_module.setdefault(cls.__module__, []).append(cls)
        for cls_list in by_module.values():
            for cls in cls_list:
                lines += class_rst(cls)
        return _parse(self, lines)


class ErrorsDirective(SphinxDirective):
    has_content = False

    def run(self) -> list[nodes.Node]:
        errors = importlib.import_module("v2i.errors")
        self.env.note_dependency(errors.__file__)
        root = errors.V2IError
        lines: list[str] = []

        def visit(cls: type, depth: int) -> None:
            builtins = [b.__name__ for b in cls.__bases__ if b.__module__ == "builtins"]
            also = f" (also a ``{'``, ``'.join(builtins)}``)" if builtins and cls is not root else ""
            doc = (inspect.getdoc(cls) or "").split("\n\n")[0].replace("\n", " ")
            lines.append("   " * depth + f"* :class:`~{cls.__module__}.{cls.__qualname__}`{also}: {doc}")
            lines.append("")
            for sub in sorted(cls.__subclasses__(), key=lambda c: c.__name__):
                if sub.__module__.startswith("v2i"):
                    visit(sub, depth + 1)

        visit(root, 0)
        return _parse(self, lines)


#: Values tried, in order, to obtain a field validator's message (the first it refuses is shown).
_BAD_VALUES: tuple[Any, ...] = (-1, -1.5, 0, float("nan"), float("inf"), "x", None, True, 10**12, "", (), 2)


def field_message(cls: type, field: attrs.Attribute) -> tuple[str, str]:
    """(bad value, message) of the first of :data:`_BAD_VALUES` the field's validator refuses (or two empties)."""
    from v2i.errors import V2IError

    for bad in _BAD_VALUES:
        try:
            field.validator(None, field, bad)
        except V2IError as e:
            return _fmt(bad), " ".join(str(e).split())
        except Exception:  # noqa: BLE001 - a validator that reads other fields of its instance
            continue
    return "", ""


def _table(header: list[str], rows: list[list[str]], widths: str) -> list[str]:
    out = [".. list-table::", "   :header-rows: 1", f"   :widths: {widths}", ""]
    for row in [header, *rows]:
        out.append(f"   * - {row[0]}")
        out += [f"     - {c}" for c in row[1:]]
    return out + [""]


def _lit(text: str) -> str:
    return f"``{text}``" if text else ""


def _msg(text: str) -> str:
    return text.replace("|", r"\|").replace("*", r"\*").replace("`", "'") if text else "(accepted: rule not checked)"


def inputs_rst(modules) -> list[str]:
    """The page of validated inputs (see the module docstring)."""
    import argparse

    from v2i.cli import CliError, build_parser
    from v2i.rules import RULES

    out: list[str] = []
    for where, title in (("run", "Run descriptions"), ("experiment", "Experiment files"), ("cli", "Command line")):
        rows = []
        for r in RULES:
            if r.where != where:
                continue
            msg = r.message()
            if not msg:
                logger.warning("v2i-inputs: %s accepts its example %r", r.parameter, r.example)
            rows.append([_lit(r.parameter), _msg(r.rule), _lit(_fmt(r.example)), _msg(msg)])
        out += [title, "-" * len(title), ""]
        out += _table(["input", "rule", "bad value", "message"], rows, "14 30 16 40")
    title = "Options of the command line"
    out += [title, "-" * len(title), ""]
    out += [
        "Options with a type or a list of choices are checked as they are parsed (the message shown is "
        "for the value ``x``, or for ``x`` among the choices); the others are run settings, checked as the "
        "field of the same name below (``--penetration`` as ``RunConfig.penetration``), or paths checked "
        "when they are opened.",
        "",
    ]
    rows = []

    def walk(parser: argparse.ArgumentParser, words: tuple[str, ...]) -> None:
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sub in a.choices.items():
                    walk(sub, (*words, name))
            elif a.option_strings and not isinstance(a, (argparse._HelpAction, argparse._VersionAction)):
                if a.type is None and a.choices is None:
                    continue
                try:
                    parser.parse_args([a.option_strings[-1], "x"])
                    msg = ""
                except CliError as e:
                    msg = str(e)
                except SystemExit:  # pragma: no cover - parsers raise CliError
                    msg = ""
                rule = getattr(a.type, "__name__", "") if a.type is not None else ""
                if a.choices is not None:
                    rule = "one of " + ", ".join(map(str, a.choices))
                rows.append([_lit(" ".join(words) + " " + a.option_strings[-1]), _msg(rule), _msg(msg)])

    walk(build_parser(), ("v2i",))
    out += _table(["option", "rule", "message"], rows, "24 26 50")
    title = "Fields of the parameter classes"
    out += [title, "-" * len(title), ""]
    out += [
        "Every validated field of every checked attrs class (:doc:`parameters` gives their defaults and "
        "meanings). The message is the validator's own, for the first of the values "
        + ", ".join(f"``{_fmt(b)}``" for b in _BAD_VALUES)
        + " it refuses.",
        "",
    ]
    rows = []
    for cls in checked_classes(modules):
        for f in attrs.fields(cls):
            if f.validator is None or not f.init or f.name.startswith("_"):
                continue
            bad, msg = field_message(cls, f)
            shown = _msg(msg) if msg else "(the rule reads other fields of the instance: see the rule)"
            rows.append([_lit(f"{cls.__qualname__}.{f.name}"), _msg(rule_text(f.validator)), _lit(bad), shown])
        post = getattr(cls, "__attrs_post_init__", None)
        if post is not None and post.__qualname__.startswith(cls.__qualname__):
            for m in _messages(post):
                rows.append([_lit(cls.__qualname__), _msg(m), "(between fields)", _msg(m)])
    out += _table(["field", "rule", "bad value", "message"], rows, "22 28 10 40")
    return out


class InputsDirective(SphinxDirective):
    has_content = False

    def run(self) -> list[nodes.Node]:
        modules = walk_modules("v2i", ("v2i.testing",))
        for mod in modules:
            if getattr(mod, "__file__", None):
                self.env.note_dependency(mod.__file__)
        return _parse(self, inputs_rst(modules))


#: The probe runs of ``v2i-indicators``: this base run, then each registered name of each axis
#: swapped in alone, and the base run under the open-loop ``fixed`` controller.
PROBE = {
    "scenario": "single-junction",
    "demand": 600.0,
    "penetration": 0.5,
    "duration": 90.0,
    "controller": "election",
    "traffic": "ca",
    "comm": "statistical",
    "protocol": "paper",
    "seed": 0,
}
_GROUPS = (
    ("traffic", "Traffic"),
    ("communication", "Communication"),
    ("protocol", "Protocol"),
    ("faults", "Faults"),
    ("security", "Security"),
    ("description", "What ran"),
)


def probe_runs() -> list[tuple[str, str, Any]]:
    """(axis, name, Result or the reason it did not run) for every probe run."""
    import attrs as _attrs

    from v2i import comm, protocols, traffic
    from v2i.config import RunConfig
    from v2i.errors import BackendUnavailable, IncompatibleBackends
    from v2i.resolve import run_config

    base = RunConfig(**PROBE)
    changes: list[tuple[str, str, dict[str, Any]]] = []
    for axis, registry in (("traffic", traffic.BACKENDS), ("comm", comm.BACKENDS), ("protocol", protocols.PROTOCOLS)):
        for name in registry.names():
            changes.append((axis, name, {axis: name}))
    changes.append(("controller", "fixed", {"controller": "fixed"}))
    out = []
    seen: dict[Any, Any] = {}
    for axis, name, change in changes:
        cfg = _attrs.evolve(base, **change)
        if cfg not in seen:  # the base run is the probe of its own names on every axis: run once
            try:
                seen[cfg] = run_config(cfg)
            except (BackendUnavailable, IncompatibleBackends) as e:
                seen[cfg] = f"not run: {e}"
        out.append((axis, name, seen[cfg]))
    return out


def _value_text(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return f"{len(value)} keys" if value else "{}"
    return str(value)


def indicators_rst() -> list[str]:
    """reStructuredText of the indicator reference: definitions, probe nulls, extras, values."""
    from v2i.result import INDICATORS

    runs = probe_runs()
    done = [(axis, name, r) for axis, name, r in runs if not isinstance(r, str)]

    def col(axis: str, name: str) -> str:
        return f"{axis} ``{name}``"

    # One column per distinct run: the base run is the probe of its own name on every axis.
    distinct: list[tuple[str, Any]] = []
    for axis, name, r in done:
        for k, (label, other) in enumerate(distinct):
            if other is r:
                distinct[k] = (f"{label}, {col(axis, name)}", r)
                break
        else:
            distinct.append((col(axis, name), r))

    out: list[str] = []
    for group, title in _GROUPS:
        members = [i for i in INDICATORS if i.group == group]
        if not members:
            continue
        out += [title, "-" * len(title), ""]
        out += [
            ".. list-table::",
            "   :header-rows: 1",
            "   :widths: 22 10 48 20",
            "",
            "   * - indicator",
            "     - unit",
            "     - definition",
            "     - null in the probe runs",
        ]
        for ind in members:
            nulls = [col(a, n) for a, n, r in done if getattr(r, ind.name) is None]
            where = ", ".join(nulls) if nulls else "never"
            definition = ind.definition[:1].upper() + ind.definition[1:] + "."
            unit = "dimensionless" if ind.unit == "-" else ind.unit  # a lone "-" would be a bullet list
            out += [f"   * - ``{ind.name}``", f"     - {unit}", f"     - {definition}", f"     - {where}"]
        out.append("")
    out += ["Counters of each part", "---------------------", ""]
    out += [
        "The keys of ``comm_extra`` (set by the comm backend), ``protocol_extra`` (the protocol) and",
        "``traffic_extra`` (the traffic backend) in each probe run.",
        "",
        ".. list-table::",
        "   :header-rows: 1",
        "   :widths: 16 28 28 28",
        "",
        "   * - probe run",
        "     - ``comm_extra``",
        "     - ``protocol_extra``",
        "     - ``traffic_extra``",
    ]
    for label, r in distinct:
        cells = [
            ", ".join(f"``{k}``" for k in sorted(getattr(r, f))) or "(none)"
            for f in ("comm_extra", "protocol_extra", "traffic_extra")
        ]
        out += [f"   * - {label}", *(f"     - {c}" for c in cells)]
    out.append("")
    out += ["Values in the probe runs", "------------------------", ""]
    base = ", ".join(f"{k} ``{v}``" for k, v in PROBE.items())
    out += [
        f"Each column is one run of {PROBE['duration']:g} s. The first is the base run ({base}),",
        "the probe of its own names; each other column swaps the part named in its header in alone",
        "(controller ``fixed``: the open-loop program, which reads no V2I message). Short runs: the",
        "values show what each part produces, not results to compare.",
        "",
    ]
    skipped = [(a, n, r) for a, n, r in runs if isinstance(r, str)]
    for a, n, why in skipped:
        out += [f"* {a} ``{n}``: {why}", ""]
    numeric = [i for i in INDICATORS if i.group != "description" and not i.name.endswith("_extra")]
    widths = " ".join(["22"] + [str(max(6, 78 // max(1, len(distinct))))] * len(distinct))
    out += [".. list-table::", "   :header-rows: 1", f"   :widths: {widths}", "", "   * - indicator"]
    out += [f"     - {label}" for label, _ in distinct]
    for ind in numeric:
        out += [f"   * - ``{ind.name}``"] + [f"     - {_value_text(getattr(r, ind.name))}" for _, r in distinct]
    out.append("")
    return out


class IndicatorsDirective(SphinxDirective):
    has_content = False

    def run(self) -> list[nodes.Node]:
        result = importlib.import_module("v2i.result")
        self.env.note_dependency(result.__file__)
        return _parse(self, indicators_rst())


def _parse(directive: SphinxDirective, lines: list[str]) -> list[nodes.Node]:
    node = nodes.section()
    node.document = directive.state.document
    nested_parse_with_titles(directive.state, StringList(lines, source="<v2i-reference>"), node)
    return node.children


def _import_dotted(name: str) -> Any:
    """The object named ``name`` (``pkg.mod.Class.attr``), or None."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except Exception:  # noqa: BLE001 - not a module at this depth
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def resolve_reexport(app, env, node, contnode):
    """Resolve ``v2i.Simulation`` (a re-export) to ``v2i.simulation.Simulation``.

    Objects are documented in the module that defines them; a package that
    re-exports a name (``__all__``) makes it reachable under a shorter path,
    which is how users and docstrings write it.
    """
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    if not target.startswith("v2i"):
        return None
    obj = _import_dotted(target)
    if obj is None:
        return None
    if inspect.ismodule(obj):
        canonical = obj.__name__
    else:
        module, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
        if not (module and qual):
            return None
        canonical = f"{module}.{qual}"
    if canonical == target:
        return None
    domain = env.get_domain("py")
    return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], canonical, node, contnode)


def setup(app):
    app.add_directive("v2i-params", ParamsDirective)
    app.add_directive("v2i-errors", ErrorsDirective)
    app.add_directive("v2i-inputs", InputsDirective)
    app.add_directive("v2i-indicators", IndicatorsDirective)
    app.connect("missing-reference", resolve_reexport)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
