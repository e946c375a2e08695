"""The ``.. api-modules::`` directive: one section with ``automodule`` for every public module
of the packages it names, found by walking them, so that a new module is on the site without
an edit here.

Arguments: the packages (``tbz_drake.systems``). Option ``:exclude:``, packages to leave out
(with their modules); ``:shallow:``, list only the named packages' own modules, not their
subpackages'. A package's own page entry has no members (its modules document them once).
"""

import importlib
import pkgutil
from typing import ClassVar

from docutils import nodes
from docutils.parsers.rst import Directive, directives
from docutils.statemachine import StringList


def modules_of(package, exclude=(), shallow=False):
    """The names of ``package`` and its public modules, in order, without ``exclude``."""
    root = importlib.import_module(package)
    names = [package]
    if hasattr(root, "__path__"):
        walk = (pkgutil.iter_modules(root.__path__, package + ".") if shallow
                else pkgutil.walk_packages(root.__path__, package + "."))
        for info in walk:
            leaf = info.name.rsplit(".", 1)[-1]
            if leaf.startswith("_") or any(info.name == e or info.name.startswith(e + ".")
                                           for e in exclude):
                continue
            names.append(info.name)
    return names


def module_rst(names):
    out = []
    for name in names:
        title = f"``{name}``"
        out += [title, "-" * len(title), "", f".. automodule:: {name}"]
        if hasattr(importlib.import_module(name), "__path__"):
            out.append("   :no-members:")
        out.append("")
    return out


class ApiModules(Directive):
    required_arguments = 1
    optional_arguments = 10
    option_spec: ClassVar[dict] = {"exclude": directives.unchanged, "shallow": directives.flag}

    def run(self):
        exclude = [e.strip() for e in self.options.get("exclude", "").split(",") if e.strip()]
        names = []
        for package in self.arguments:
            names += [n for n in modules_of(package, exclude, "shallow" in self.options)
                      if n not in names]
        section = nodes.section()
        section.document = self.state.document
        self.state.nested_parse(StringList(module_rst(names), source="api-modules"),
                                self.content_offset, section, match_titles=True)
        return section.children


def setup(app):
    app.add_directive("api-modules", ApiModules)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
