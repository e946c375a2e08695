"""Reading typed configs from YAML: the generic half of the scenario (its types are
:mod:`tbz_drake.scenario`).

A config is a tree of dataclasses. A field whose type is a ``typing.Union`` of dataclasses is a
*choice*: in YAML its value carries the tag of one member, ``controller: !Ibvs {gain: 2}``, as
pydrake's ``yaml_load_typed`` reads it (Drake's ``hardware_sim`` scenarios do the same).

:func:`merge` is the one path from YAML to a config: it reads the text (keeping the tags), checks
every key and value against the schema with a one-line ``ValueError`` that names the field, then
lets ``yaml_load_typed`` apply the text over the config so far (``defaults=``), which merges
deeply: a file over the defaults, an inline override over the file, a sweep's trial over that.

Two rules make the merge what a reader expects:

* a choice written **without a tag** keeps the type it has so far and changes only the fields
  given (``controller: {gain: 3}`` over an ``!Ibvs`` sets its gain). pydrake alone would read an
  untagged mapping as the union's first member;
* a field of a single dataclass type accepts its own tag (``arm: !Simulated {...}``), so a
  scenario stays valid when the field later becomes a choice.
"""

import dataclasses
import difflib
import json
import math
import re
import types
import typing

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

#: A YAML 1.2 float without a dot (``3e-3``), which PyYAML's YAML 1.1 reads as a string.
_YAML12_FLOAT = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$")


class Tagged:
    """A YAML node with a local tag: ``!Name value``."""

    __slots__ = ("tag", "value")

    def __init__(self, tag, value):
        self.tag, self.value = tag, value

    def __eq__(self, other):
        return isinstance(other, Tagged) and (self.tag, self.value) == (other.tag, other.value)

    def __repr__(self):
        return f"Tagged({self.tag!r}, {self.value!r})"


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that keeps ``!Name`` tags as :class:`Tagged` nodes."""


def _construct_tagged(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        value = loader.construct_mapping(node, deep=True)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        value = loader.construct_scalar(node) or None
    return Tagged(suffix, value)


_Loader.add_multi_constructor("!", _construct_tagged)


def read_yaml(text, source):
    """The data of a YAML document, with tags as :class:`Tagged`; ``{}`` for an empty one.

    Raises ``ValueError`` with one line naming ``source`` for a syntax error or a top level
    that is not a mapping."""
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or " ".join(str(error).split())
        raise ValueError(f"{source}: YAML syntax error{where}: {problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{source}: the top level must be a mapping of field: value, got "
                         f"{type_name(data)}")
    return data


def type_name(value):
    """How a YAML value reads in an error message: ``a number``, ``a string``, ..."""
    if isinstance(value, Tagged):
        return f"!{value.tag}"
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a mapping", type(None): "nothing"}.get(
                type(value), type(value).__name__)


def is_union(annotation):
    """Whether ``annotation`` is a union, ``Union[A, B]`` or ``A | B``."""
    return typing.get_origin(annotation) in (typing.Union, types.UnionType)


def choices_of(annotation):
    """The member dataclasses of a choice field's ``Union`` annotation (``None`` excluded), or
    ``None`` when the field is not a choice."""
    if not is_union(annotation):
        return None
    members = [a for a in typing.get_args(annotation) if a is not type(None)]
    if len(members) > 1 and all(dataclasses.is_dataclass(a) for a in members):
        return tuple(members)
    return None


def tags(members):
    """``!A, !B or !C`` for an error message."""
    names = [f"!{m.__name__}" for m in members]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


def _optional_member(annotation):
    """``X`` for ``Optional[X]`` (a Union of one type and None), else ``None``."""
    if is_union(annotation):
        members = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(members) == 1 and type(None) in typing.get_args(annotation):
            return members[0]
    return None


def _show(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check(data, schema, current=None, name=""):
    """``data`` checked against the dataclass ``schema`` and normalised for ``yaml_load_typed``.

    ``current`` is the config that ``data`` will be merged over (or ``None``): an untagged
    choice is tagged with its current type (module docstring). Raises ``ValueError`` with one
    line naming the field for an unknown field (with the closest name), a wrong type, an
    unknown tag or a non-finite number."""
    return _check_dataclass(data, schema, current, name)


def _field(name, key):
    return f"{name}.{key}" if name else str(key)


def _check_dataclass(data, schema, current, name):
    if data is None:
        data = {}
    if not isinstance(data, dict):
        where = name or "the scenario"
        raise ValueError(f"{where}: expected a mapping of fields, got {type_name(data)} "
                         f"({_show(data)})")
    hints = typing.get_type_hints(schema)
    out = {}
    for key, value in data.items():
        if not isinstance(key, str) or key not in hints:
            close = difflib.get_close_matches(str(key), list(hints), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            shown = key if isinstance(key, str) and key.isidentifier() else repr(key)
            owner = f" of !{schema.__name__}" if name else ""
            raise ValueError(f"{_field(name, shown)}: unknown field{owner}{hint}")
        sub = getattr(current, key, None) if current is not None else None
        out[key] = _check_value(value, hints[key], sub, _field(name, key))
    return out


def _check_value(value, annotation, current, name):
    members = choices_of(annotation)
    if members is not None:
        return _check_choice(value, members, current, name)
    inner = _optional_member(annotation)
    if inner is not None:
        if value is None:
            return None
        annotation = inner
    if dataclasses.is_dataclass(annotation):
        if isinstance(value, Tagged):
            if value.tag != annotation.__name__:
                raise ValueError(f"{name}: unknown type !{value.tag}; the only type here is "
                                 f"!{annotation.__name__}")
            value = value.value
        return _check_dataclass(value, annotation, current, name)
    if isinstance(value, Tagged):
        raise ValueError(f"{name}: a tag (!{value.tag}) is not expected here")
    origin = typing.get_origin(annotation)
    if origin is list:
        if not isinstance(value, list):
            raise ValueError(f"{name}: expected a list, got {type_name(value)} ({_show(value)})")
        (item,) = typing.get_args(annotation)
        return [_check_value(v, item, None, f"{name}[{k}]") for k, v in enumerate(value)]
    if annotation is float:
        if isinstance(value, str) and _YAML12_FLOAT.match(value):
            value = float(value)  # YAML 1.2 reads 3e-3 as a number; PyYAML (1.1) does not
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name}: expected a number, got {type_name(value)} "
                             f"({_show(value)})")
        if not math.isfinite(value):
            raise ValueError(f"{name}: must be finite, got {value}")
    elif annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name}: expected an integer, got {type_name(value)} "
                             f"({_show(value)})")
    elif annotation is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{name}: expected true or false, got {type_name(value)} "
                             f"({_show(value)})")
    elif annotation is str and not isinstance(value, str):
        raise ValueError(f"{name}: expected a string, got {type_name(value)} "
                         f"({_show(value)})")
    return value


def _check_choice(value, members, current, name):
    by_tag = {m.__name__: m for m in members}
    if isinstance(value, Tagged):
        cls = by_tag.get(value.tag)
        if cls is None:
            close = difflib.get_close_matches(value.tag, list(by_tag), n=1)
            hint = f"; did you mean !{close[0]}?" if close else ""
            raise ValueError(f"{name}: unknown type !{value.tag}; choose from {tags(members)}"
                             f"{hint}")
        body = value.value
    elif isinstance(value, dict) or value is None:
        cls = type(current) if isinstance(current, members) else members[0]
        body = value
    else:
        raise ValueError(f"{name}: expected one of {tags(members)} with its fields (for example "
                         f"{name.rsplit('.', 1)[-1]}: !{members[0].__name__} {{}}), got "
                         f"{type_name(value)} ({_show(value)})")
    sub = current if isinstance(current, cls) else None
    return Tagged(cls.__name__, _check_dataclass(body, cls, sub, f"{name}"))


def merge(config, data, source="scenario_text"):
    """``config`` with ``data`` applied over it, deeply (module docstring): a new object of the
    same type; ``config`` is not changed.

    ``data`` is YAML text, or data as :func:`read_yaml` returns it (or as :func:`to_data`
    builds it). Raises ``ValueError`` with one line naming ``source`` and the field."""
    schema = type(config)
    if isinstance(data, str):
        data = read_yaml(data, source)
    checked = check(data, schema, config)
    if not checked:
        return dataclasses.replace(config)
    try:
        return yaml_load_typed(schema=schema, data=flow(checked), defaults=config)
    except (RuntimeError, ValueError, TypeError, AssertionError) as error:
        raise ValueError(f"{source}: {' '.join(str(error).split())}") from None


def to_data(value, default=None):
    """The data (as :func:`read_yaml` gives it) that turns ``default`` into ``value`` under
    :func:`merge`: only the fields that differ, with every choice tagged. With ``default``
    ``None`` every field is given."""
    hints = typing.get_type_hints(type(value))
    out = {}
    for f in dataclasses.fields(value):
        v = getattr(value, f.name)
        d = getattr(default, f.name) if default is not None else None
        if default is not None and v == d:
            continue
        members = choices_of(hints[f.name])
        if members is not None:
            out[f.name] = Tagged(type(v).__name__, to_data(v, d if type(d) is type(v) else None))
        elif dataclasses.is_dataclass(v):
            out[f.name] = to_data(v, d if type(d) is type(v) else None)
        elif isinstance(v, list):
            out[f.name] = _plain(v)
        else:
            out[f.name] = v
    return out


def _plain(value):
    if dataclasses.is_dataclass(value):
        return to_data(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def dump(config, defaults=None):
    """``config`` as block YAML (Drake's ``yaml_dump_typed``), with ``defaults`` only the fields
    that differ from it. Loading the text over ``defaults`` (or over the schema's default
    config) with :func:`merge` gives ``config`` back exactly."""
    return yaml_dump_typed(config, schema=type(config),
                           **({} if defaults is None else {"defaults": defaults}))


def _scalar(value):
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(float(value))
    if isinstance(value, int):
        return str(int(value))
    text = str(value)
    plain = text and all(c.isalnum() or c in "_-./" for c in text) and not text[0].isdigit()
    if plain and text.lower() not in ("true", "false", "null", "yes", "no", "on", "off", "y", "n"):
        return text
    return json.dumps(text)


def flow(data):
    """Readable flow-style YAML of data with tags: ``!Tbz {refine: !NoRefine {}}``."""
    if isinstance(data, Tagged):
        return f"!{data.tag} {flow(data.value if data.value is not None else {})}"
    if isinstance(data, dict):
        return "{" + ", ".join(f"{_scalar(k)}: {flow(v)}" for k, v in data.items()) + "}"
    if isinstance(data, list):
        return "[" + ", ".join(flow(v) for v in data) + "]"
    return _scalar(data)


def to_yaml(data, width=96, indent=0):
    """Readable block-style YAML of data with tags (a mapping): each value on its key's line
    when it fits in ``width`` columns, else nested below it."""
    pad = " " * indent
    lines = []
    for key, value in data.items():
        head = f"{pad}{_scalar(key)}:"
        one = f"{head} {flow(value)}"
        if len(one) <= width:
            lines.append(one)
            continue
        tag, body = (f" !{value.tag}", value.value) if isinstance(value, Tagged) else ("", value)
        if isinstance(body, dict) and body:
            lines.append(head + tag)
            lines.append(to_yaml(body, width, indent + 2))
        elif isinstance(body, list) and body:
            lines.append(head + tag)
            lines += [f"{pad}  - {flow(item)}" for item in body]
        else:
            lines.append(one)
    return "\n".join(lines)
