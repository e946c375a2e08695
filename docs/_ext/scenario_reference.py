"""The ``.. scenario-reference::`` directive: every field of :class:`tbz_drake.scenario.Scenario`
and of the dataclasses inside it, with its type, default and docstring, read from the code so
that the page cannot drift from it.

Field docstrings are the string literals that follow each field in the class body (read with
``ast``, since Python keeps no attribute docstrings at runtime).
"""

import ast
import dataclasses
import inspect
import textwrap
import typing

from docutils.parsers.rst import Directive
from docutils.statemachine import StringList

from tbz_drake.schema import is_union


def field_docstrings(cls):
    """``{field: docstring}`` of a dataclass, from the literals after its fields (in the class
    and the dataclasses it derives from)."""
    out = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass) or klass is object:
            continue
        tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        body = tree.body[0].body
        for node, after in zip(body, [*body[1:], None], strict=False):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                out[node.target.id] = inspect.cleandoc(after.value.value)
    return out


def _short(annotation):
    if isinstance(annotation, type) and not typing.get_args(annotation):
        return annotation.__name__
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if is_union(annotation):
        members = [a for a in args if a is not type(None)]
        if len(members) == 1:
            return f"{_short(members[0])} | None"
        if all(dataclasses.is_dataclass(a) for a in members):
            return " | ".join(f"!{a.__name__}" for a in members)
    if origin is list:
        return f"list[{_short(args[0])}]"
    return str(annotation).replace("typing.", "")


def type_name(annotation):
    """A short name of a field's type: ``float``, ``list[list[float]]``, ``Pose | None``,
    ``!Zooming | !Showing`` for a choice."""
    return _short(annotation)


def default_of(field):
    if field.default is not dataclasses.MISSING:
        value = field.default
    elif field.default_factory is not dataclasses.MISSING:
        value = field.default_factory()
    else:
        return "(required)"
    if dataclasses.is_dataclass(value):
        if field.type is not type(value) and not isinstance(field.type, type):
            return f"!{type(value).__name__}"  # a choice: its default type
        return ", ".join(f"{f.name}: {getattr(value, f.name)!r}" for f in dataclasses.fields(value))
    return repr(value)


def dataclass_tree(root):
    """``root`` and every dataclass its fields hold (once each, in order of first use)."""
    order, todo = [], [root]
    while todo:
        cls = todo.pop(0)
        if cls in order:
            continue
        order.append(cls)
        for hint in typing.get_type_hints(cls).values():
            for candidate in (hint, *typing.get_args(hint)):
                if dataclasses.is_dataclass(candidate):
                    todo.append(candidate)
    return order


def reference_rows(cls):
    """``[(field, type, default, docstring)]`` of one dataclass."""
    hints = typing.get_type_hints(cls)
    docs = field_docstrings(cls)
    return [(f.name, type_name(hints[f.name]), default_of(f), docs.get(f.name, ""))
            for f in dataclasses.fields(cls)]


def _cell(text, indent="       "):
    lines = (text or "-").splitlines() or ["-"]
    return [lines[0]] + [indent + line if line else "" for line in lines[1:]]


def reference_rst(root):
    """The reference as reStructuredText: a section and a table per dataclass."""
    out = []
    for cls in dataclass_tree(root):
        title = f"``{cls.__name__}``"
        out += [title, "-" * len(title), ""]
        summary = inspect.cleandoc(cls.__doc__ or "").split("\n\n")[0]
        out += [f"{summary} (:class:`{cls.__module__}.{cls.__qualname__}`)", ""]
        if not dataclasses.fields(cls):
            out += ["No fields: the tag alone, ``!" + cls.__name__ + " {}``.", ""]
            continue
        out += [".. list-table::", "   :header-rows: 1", "   :widths: 18 14 20 48", "",
                "   * - field", "     - type", "     - default", "     - meaning"]
        for name, kind, default, doc in reference_rows(cls):
            out.append(f"   * - ``{name}``")
            out.append(f"     - ``{kind}``")
            out.append(f"     - ``{default}``")
            cell = _cell(doc)
            out.append(f"     - {cell[0]}")
            out += cell[1:]
        out.append("")
    return out


class ScenarioReference(Directive):
    has_content = False

    def run(self):
        from tbz_drake.scenario import Scenario

        lines = reference_rst(Scenario)
        node = self.state.document.reporter  # noqa: F841 - keeps the reporter in scope
        container = []
        view = StringList(lines, source="scenario-reference")
        from docutils import nodes

        section = nodes.section()
        section.document = self.state.document
        self.state.nested_parse(view, self.content_offset, section, match_titles=True)
        container.extend(section.children)
        return container


def setup(app):
    app.add_directive("scenario-reference", ScenarioReference)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
