"""Every choice of a config is a type that carries its behaviour: no config field is a string
that code compares, and the ``!Tbz`` controller asks none of its own choices what it is."""

import ast
import dataclasses
import typing
from pathlib import Path

import tbz_drake
from tbz_drake import schema
from tbz_drake.app.sweep.sampling import SweepConfig
from tbz_drake.scenario import Scenario

PACKAGE = Path(tbz_drake.__file__).parent

#: The string fields that are names, not choices: each is passed on as it is, and why.
NAMES = {
    ("Rendered", "backend"): "Drake's RenderEngineVtkParams.backend, passed to Drake as given",
    ("LcmImages", "backend"): "the same, for the station's renderer",
    ("LcmImages", "onboard_channel"): "an LCM channel name",
    ("LcmImages", "teacher_channel"): "an LCM channel name",
    ("LcmIiwa", "lcm_url"): "an LCM URL",
    ("LcmIiwa", "status_channel"): "an LCM channel name",
    ("LcmIiwa", "command_channel"): "an LCM channel name",
    ("FromModel", "file"): "a model file's path",
    ("FromModel", "base_frame"): "a frame name of that model",
    ("FromModel", "flange_frame"): "a frame name of that model",
}


def config_types(root):
    """Every dataclass a config of type ``root`` can hold, through its choices and lists."""
    seen, todo = set(), [root]
    while todo:
        cls = todo.pop()
        if cls in seen:
            continue
        seen.add(cls)
        for hint in typing.get_type_hints(cls).values():
            stack = [hint]
            while stack:
                t = stack.pop()
                if isinstance(t, type) and dataclasses.is_dataclass(t):
                    todo.append(t)
                stack.extend(typing.get_args(t))
    return seen


def string_fields(cls):
    """``(type name, field)`` of the fields of ``cls`` typed ``str`` or ``Optional[str]``."""
    hints = typing.get_type_hints(cls)
    return [(cls.__name__, f.name) for f in dataclasses.fields(cls)
            if hints[f.name] is str or str in typing.get_args(hints[f.name])]


def test_no_config_field_is_a_string_choice():
    types = config_types(Scenario) | config_types(SweepConfig)
    assert len(types) > 40  # the walk reaches the choices' types, not only the top
    found = {pair for cls in types for pair in string_fields(cls)}
    assert found - set(NAMES) == set(), "string fields that may be choices"
    assert set(NAMES) <= found  # the list names only fields that exist


def test_the_walk_sees_a_string_choice_where_there_is_one():
    @dataclasses.dataclass
    class Inner:
        how: str = "mean"

    @dataclasses.dataclass
    class Outer:
        inner: Inner | None = None
        items: list[Inner] = dataclasses.field(default_factory=list)

    assert config_types(Outer) == {Outer, Inner}
    assert string_fields(Inner) == [("Inner", "how")]


def test_every_choice_field_is_a_union_of_config_types():
    """The choices the issue named are types now, each member a dataclass."""
    from tbz_drake.arms.chain import Qp
    from tbz_drake.cameras.ideal import FeatureFault
    from tbz_drake.control.refine_params import RefineParams
    from tbz_drake.controllers.ibvs import Ibvs
    from tbz_drake.controllers.tbz import Planar

    for cls, name in ((Ibvs, "interaction"), (Ibvs, "depths"), (RefineParams, "interaction"),
                      (Planar, "normal"), (FeatureFault, "kind"), (Qp, "solver")):
        members = schema.choices_of(typing.get_type_hints(cls)[name])
        assert members and all(dataclasses.is_dataclass(m) for m in members), (cls, name)


def test_the_tbz_controller_asks_none_of_its_choices_what_it_is():
    path = PACKAGE / "controllers" / "tbz.py"
    tree = ast.parse(path.read_text())
    own = {node.name for node in tree.body if isinstance(node, ast.ClassDef)}
    asked = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id == "isinstance" and len(node.args) == 2):
            names = {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)}
            if names & own:
                asked.append(f"line {node.lineno}: {ast.unparse(node)}")
    assert own >= {"Planar", "VanishingPoints", "ImageRefine", "NoRefine", "Fused", "Chain"}
    assert asked == []


def test_mode_strings_are_gone_from_the_controllers():
    """``mode`` is never rebuilt from the rotation's type."""
    for path in (PACKAGE / "controllers" / "tbz.py",
                 PACKAGE / "systems" / "homography_estimator.py",
                 PACKAGE / "control" / "fused.py", PACKAGE / "control" / "estimator.py"):
        text = path.read_text()
        assert '"vanishing_points" if' not in text and 'mode="planar"' not in text, path
        assert "normal_policy" not in text, path
