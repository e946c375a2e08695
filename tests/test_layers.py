"""The library never imports the application (tbz_drake.app), not even lazily inside a
function; and the project cites only what ships with it."""

import ast
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tbz_drake"
LIBRARY = sorted(p for p in PACKAGE.rglob("*.py") if "app" not in p.relative_to(PACKAGE).parts)


def imported_modules(path):
    """Every module named by an import statement anywhere in ``path``."""
    names = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
            names += [f"{node.module}.{alias.name}" for alias in node.names]
    return names


def test_the_library_is_most_of_the_package():
    names = {p.relative_to(PACKAGE).as_posix() for p in LIBRARY}
    assert {"builder.py", "controllers/socket.py", "scene.py", "scenario.py", "schema.py",
            "control/controller.py", "systems/meshcat_overlay.py"} <= names


SYSTEMS = sorted((PACKAGE / "systems").glob("*.py"))


@pytest.mark.parametrize("path", SYSTEMS, ids=lambda p: p.name)
def test_systems_hold_only_parameters(path):
    """No method of a system but its constructor assigns to an attribute: whatever changes
    while simulating is state in the Context (docs/design.md section 14)."""
    assigned = []
    for cls in (n for n in ast.parse(path.read_text()).body if isinstance(n, ast.ClassDef)):
        for method in (n for n in cls.body
                       if isinstance(n, ast.FunctionDef) and n.name != "__init__"):
            for node in ast.walk(method):
                targets = (node.targets if isinstance(node, ast.Assign)
                           else [node.target] if isinstance(node, ast.AugAssign) else [])
                assigned += [f"{cls.name}.{method.name}: self.{t.attr}" for t in targets
                             if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name)
                             and t.value.id == "self"]
    assert not assigned, assigned


@pytest.mark.parametrize("path", LIBRARY, ids=lambda p: p.relative_to(PACKAGE).as_posix())
def test_no_library_module_imports_the_application(path):
    bad = [name for name in imported_modules(path)
           if name == "tbz_drake.app" or name.startswith("tbz_drake.app.")]
    assert not bad, f"{path.relative_to(ROOT)} imports the application: {bad}"


#: The library's layers, lowest first: a module may import from its own part and from the layers
#: below it, never from one above (nor from a sibling of its own layer). The arm is a choice
#: of the scenario like the camera, the teacher and the recovery from a lost feature: above
#: the systems and the scene it builds on, below the controllers (whose
#: ``add_tbz_controller`` drives any arm's chain), the scenario that holds it and the builder
#: that wires its socket.
LAYERS = [
    {"_checks", "geometry", "signals", "phases", "schema", "messages"},
    {"vision", "legacy"},
    {"control", "config", "targets", "kinematics"},
    {"scene"},
    {"systems"},
    {"arms", "cameras", "teachers", "recovery"},
    {"controllers"},
    {"scenario"},
    {"builder", "station", "evaluation", "provenance"},
    {"simulation"},
    {"app"},
]
LAYER = {part: k for k, parts in enumerate(LAYERS) for part in parts}


def _part(path):
    """The part of the package a file belongs to: its subpackage, or its module."""
    first = path.relative_to(PACKAGE).parts[0]
    return first.removesuffix(".py")


def test_every_part_of_the_package_has_a_layer():
    parts = {_part(p) for p in PACKAGE.rglob("*.py")} - {"__init__"}
    assert parts == set(LAYER), parts ^ set(LAYER)


def test_the_arm_sits_above_what_it_builds_on_and_below_what_holds_it():
    for below in ("kinematics", "scene", "systems"):
        assert LAYER[below] < LAYER["arms"]
    for above in ("controllers", "scenario", "builder", "station", "app"):
        assert LAYER[above] > LAYER["arms"]
    assert LAYER["arms"] == LAYER["cameras"] == LAYER["teachers"]


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")),
                         ids=lambda p: p.relative_to(PACKAGE).as_posix())
def test_no_import_runs_up_the_layers(path):
    own = _part(path)
    if own == "__init__":
        return
    bad = []
    for name in imported_modules(path):
        parts = name.split(".")
        if parts[0] != "tbz_drake" or len(parts) < 2 or parts[1] not in LAYER:
            continue
        other = parts[1]
        if other != own and LAYER[other] >= LAYER[own]:
            bad.append(f"{name} (layer {LAYER[other]}, this file's {LAYER[own]})")
    assert not bad, f"{path.relative_to(ROOT)} imports up or across the layers: {bad}"


def test_the_library_judges_its_runs_and_the_tests_do_not_climb_into_the_application():
    """The ground truth, the teach floor, the verdict and the diagnosis are the library's
    (tbz_drake.evaluation): no application module defines them, and the tests' shared helpers
    import nothing of the application."""
    judged = {"truth", "add_teach_floor", "teach_floor", "verdict", "diagnose"}
    for path in sorted((PACKAGE / "app").rglob("*.py")):
        defined = {node.name for node in ast.walk(ast.parse(path.read_text()))
                   if isinstance(node, ast.FunctionDef)}
        assert not defined & judged, (path.name, defined & judged)
    helpers = imported_modules(ROOT / "tests" / "conftest.py")
    assert not [name for name in helpers if name.startswith("tbz_drake.app")], helpers


def test_the_check_itself_catches_a_lazy_import(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from tbz_drake.app.cli import main\n    return main\n")
    assert "tbz_drake.app.cli" in imported_modules(probe)


def tracked_files():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.split()
    return [ROOT / name for name in out if not name.startswith(".ci/")]


def test_nothing_points_outside_the_repository():
    pattern = re.compile(r"DESIGN\.md|\.\./shared")
    hits = []
    for path in tracked_files():
        if path.suffix in (".png", ".svg", ".html") or not path.is_file():
            continue
        for k, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if pattern.search(line) and path.name != "test_layers.py":
                hits.append(f"{path.relative_to(ROOT)}:{k}")
    assert not hits, hits


DESIGN = ROOT / "docs" / "design.md"
CITATION = re.compile(r"docs/design\.md,? sections? (\d+(?:\.\d+)?)")


def design_sections():
    return {m.group(1) for m in re.finditer(r"^#{2,3} (\d+(?:\.\d+)?)\. ", DESIGN.read_text(),
                                            flags=re.M)}


def test_design_notes_have_numbered_sections():
    sections = design_sections()
    assert {"1", "2", "3", "4", "5"} <= sections


def test_every_design_citation_resolves_to_a_section():
    sections = design_sections()
    cited, missing = 0, []
    for path in tracked_files():
        if path.suffix in (".png", ".svg", ".html") or not path.is_file():
            continue
        for k, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            for match in CITATION.finditer(line):
                cited += 1
                if match.group(1) not in sections:
                    missing.append(f"{path.relative_to(ROOT)}:{k} cites section {match.group(1)}")
    assert cited >= 15, f"only {cited} citations found: has the citation form changed?"
    assert not missing, missing
