"""The ``.. pydrake_system::`` directive: a LeafSystem's port diagram, as Drake's own docs draw
it (inputs on the left, the system in the middle, outputs on the right).

The directive's body is YAML with ``name``, ``input_ports`` and ``output_ports`` (lists of
names), the block every LeafSystem in ``tbz_drake.systems`` carries in its docstring. HTML
builders get a table styled by ``_static/pydrake_system.css``; other builders get the text.
"""

import html

import yaml
from docutils import nodes
from docutils.parsers.rst import Directive


def port_diagram_html(name, inputs, outputs):
    """The HTML of one diagram."""
    def ports(items, side):
        rows = "".join(f'<li><span class="pydrake-port">{html.escape(str(p))}</span></li>'
                       for p in items)
        return f'<td class="pydrake-{side}"><ul>{rows}</ul></td>'

    return ('<table class="pydrake-system"><tbody><tr>'
            f'{ports(inputs, "inputs")}'
            f'<td class="pydrake-name">{html.escape(str(name))}</td>'
            f'{ports(outputs, "outputs")}'
            '</tr></tbody></table>')


def parse_block(text):
    """``(name, inputs, outputs)`` of a directive body; ``ValueError`` names what is wrong."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"not YAML: {' '.join(str(error).split())}") from None
    if not isinstance(data, dict) or "name" not in data:
        raise ValueError("needs a mapping with 'name', 'input_ports' and 'output_ports'")
    unknown = set(data) - {"name", "input_ports", "output_ports"}
    if unknown:
        raise ValueError(f"unknown key {sorted(unknown)[0]!r}")
    inputs, outputs = data.get("input_ports") or [], data.get("output_ports") or []
    if not isinstance(inputs, list) or not isinstance(outputs, list):
        raise ValueError("input_ports and output_ports must be lists")
    return str(data["name"]), [str(p) for p in inputs], [str(p) for p in outputs]


class PydrakeSystem(Directive):
    has_content = True

    def run(self):
        try:
            name, inputs, outputs = parse_block("\n".join(self.content))
        except ValueError as error:
            raise self.error(f"pydrake_system: {error}") from None
        diagram = nodes.raw("", port_diagram_html(name, inputs, outputs), format="html")
        text = (f"{name}: inputs {', '.join(inputs) or '(none)'}; "
                f"outputs {', '.join(outputs) or '(none)'}")
        container = nodes.container(classes=["pydrake-system-block"])
        container += diagram
        container += nodes.raw("", text, format="latex")
        return [container]


def setup(app):
    app.add_directive("pydrake_system", PydrakeSystem)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
