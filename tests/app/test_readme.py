"""The Python examples of the README and the documentation pages run as written, and do what
the text says."""

import json
import re
from pathlib import Path

import numpy as np

from tbz_drake.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
# docs/extending.md's examples are files of a new controller: tests/test_extending.py runs them.
SOURCES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").glob("*.md")
                                       if p.name != "extending.md")]
BLOCKS = [(source, block) for source in SOURCES
          for block in re.findall(r"```python\n(.*?)```", source.read_text(), flags=re.S)]


def run_block(marker, monkeypatch):
    """Run the example with ``marker``; where it is on two pages, they must be the same."""
    found = [(s, b) for s, b in BLOCKS if marker in b]
    assert found and len({b for _, b in found}) == 1, [str(s) for s, _ in found]
    source, block = found[0]
    monkeypatch.chdir(ROOT)  # the examples' paths are relative to the repository
    namespace = {}
    exec(compile(block, str(source.relative_to(ROOT)), "exec"), namespace)
    return namespace


def test_the_build_and_change_a_gain_example(monkeypatch, capsys):
    namespace = run_block("gains: {lambda_w: 2.0}", monkeypatch)
    out = capsys.readouterr().out
    value = float(re.search(r"\|e_w\| = (\S+) rad after 8 s", out).group(1))
    assert value < 1e-4  # twice the gain: converged well within 8 s
    assert namespace["built"].controller.diagram.HasSubsystemNamed("tbz_controller")
    assert namespace["scenario"].controller.gains.lambda_w == 2.0


def test_the_own_arm_example_holds_its_taught_pose(monkeypatch):
    """Run as the page shows it, the diagram starts where it is taught (the page sets the
    plant's default positions): the image is recorded at t = 0 and stays on it."""
    from pydrake.systems.analysis import Simulator

    namespace = run_block("add_tbz_controller(", monkeypatch)
    diagram, camera, recorder = namespace["diagram"], namespace["camera"], namespace["recorder"]
    simulator = Simulator(diagram)  # the page's run again, read as it goes
    context = simulator.get_mutable_context()
    errors, visible = [], []
    for t in np.arange(0.5, 2.0 + 1e-9, 0.1):
        simulator.AdvanceTo(t)
        pixels = camera.GetOutputPort("pixels").Eval(camera.GetMyContextFromRoot(context))
        valid = camera.GetOutputPort("valid").Eval(camera.GetMyContextFromRoot(context))
        p_star = recorder.GetOutputPort("p_star").Eval(recorder.GetMyContextFromRoot(context))
        e = (pixels - p_star).reshape(-1, 2)
        errors.append(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))))
        visible.append(bool(np.all(valid > 0.5)))
    recorded = recorder.GetOutputPort("recorded").Eval(recorder.GetMyContextFromRoot(context))
    assert recorded[0] > 0.5 and all(visible)
    assert max(errors) < 0.01, errors


def test_the_one_tick_example(monkeypatch, capsys):
    run_block("ctrl.step(p, p_star)", monkeypatch)
    assert capsys.readouterr().out.startswith("ok ")


def test_every_python_block_is_covered():
    markers = ("gains: {lambda_w: 2.0}", "add_tbz_controller(", "ctrl.step(p, p_star)")
    # Every example is one of the three that the tests above run, and the README has one.
    assert all(sum(m in b for m in markers) == 1 for _, b in BLOCKS)
    assert {m for m in markers for _, b in BLOCKS if m in b} == set(markers)
    assert any(s.name == "README.md" for s, _ in BLOCKS)


def _summary_blocks(path):
    return [block for block in re.findall(r"```\n(.*?)```", path.read_text(), flags=re.S)
            if "realizability residual" in block]


def probe_starts(scenario):
    """The times [s] of the frames at which the precision stage's probes start in a run of
    ``scenario``: its probe counter (in the controller's state) at 1."""
    from pydrake.systems.analysis import Simulator

    from tbz_drake.builder import build_diagram

    built = build_diagram(scenario)
    system = built.controller.diagram.GetSubsystemByName("tbz_controller")
    tick = system.tick
    stage = tick.stage
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    starts, rate = [], scenario.camera_rate_hz
    for k in range(1, int(scenario.duration * rate)):
        simulator.AdvanceTo((k + 0.5) / rate)
        state = system.get_output_port().Eval(system.GetMyContextFromRoot(context))
        if stage.fit.probe_frame(stage.fit_memory(np.asarray(state)[tick._stage_memory])) == 1:
            starts.append(k / rate)
    return starts


def _claim(pattern, *paths):
    """The numbers that ``pattern`` finds, the same on every page of ``paths``."""
    found = {tuple(re.search(pattern, " ".join(p.read_text().split())).groups()) for p in paths}
    assert len(found) == 1, found
    return [float(x) for x in found.pop()]


def test_what_the_pages_say_of_the_demo_is_what_the_demo_does(tmp_path, capsys):
    from tbz_drake.app.cli import main

    pages = (ROOT / "README.md", ROOT / "docs" / "getting-started.md")
    assert main(["run", "--out", str(tmp_path / "demo"), "--no-replay", "--no-figures"]) == 0
    printed = capsys.readouterr().out
    blocks = [b for p in pages for b in _summary_blocks(p)]
    assert len(blocks) == 2
    for block in blocks:  # every line of the quoted summary, but the machine's speed
        for line in block.splitlines():
            if re.match(r"\s*(wall time|real-time factor)|wrote into", line):
                continue
            if "verdict" in line:  # a twist at round-off: its digits follow numpy's build
                quoted = [float(x) for x in re.findall(r"\d\.\d\de-\d+", line)]
                got = re.search(r"verdict \(last second\).*", printed).group(0)
                measured = [float(x) for x in re.findall(r"\d\.\d\de-\d+", got)]
                assert max(quoted) < 1e-12 and max(measured) < 1e-12, (line, got)
                continue
            assert line in printed, line
    # "they level off by 3 s at 3.4e-2 rad and 3.6e-3 ... probes from 4.6 and 6.5 s ... e_w and
    # e_v end at 5.1e-2 rad and 6.0e-3" (Figs. 3-5)
    results = json.loads((tmp_path / "demo" / "results.json").read_text())
    t = np.asarray(results["t"])
    level = _claim(r"level off by 3 s at (\S+) rad and (\d\.\de-\d)", *pages)
    end = _claim(r"`e_w` and `e_v` end at (\S+) rad and (\d\.\de-\d)", *pages)
    for key, at_3, at_end in zip(("e_w", "e_v"), level, end, strict=False):
        norm = np.linalg.norm(np.asarray(results[key]), axis=1)
        assert f"{norm[-1]:.1e}" == f"{at_end:.1e}", key
        assert f"{norm[np.searchsorted(t, 3.0)]:.1e}" == f"{at_3:.1e}", key
        # level: flat from 3 s until the first probe
        assert abs(norm[np.searchsorted(t, 4.5)] / norm[np.searchsorted(t, 3.0)] - 1) < 0.05, key
        assert norm[np.searchsorted(t, 1.1)] > 3.0 * norm[-1], key
    # "probes from 4.6 and 6.5 s ... the wiggles of Fig. 5 from 5.0 and 6.9 s": the frames
    # where the precision stage's probe counter starts, read from the controller's state
    starts = probe_starts(load_scenario())
    claimed = _claim(r"probes from (\S+) and (\S+) s", *pages)
    assert np.allclose(starts, claimed, atol=0.05), (starts, claimed)
    w = np.linalg.norm(np.asarray(results["w_E"]), axis=1)
    for start, wiggle in zip(starts, _claim(r"wiggles of Fig\. 5 from (\S+) and (\S+) s",
                                            *pages), strict=False):
        # within the probe (0.8 s), the first frame whose twist is ten times its first
        # frame's (the log samples each frame before its update: the probe's first twist is
        # the sample after its start)
        during = (t > start) & (t <= start + 0.8)
        big = t[during][w[during] > 10.0 * w[during][0]]
        assert big.size and abs(big[0] - wiggle) < 0.05, (start, wiggle, big[:1])
    # "With the paper's laws alone both keep falling, to 4e-10 and 1.4e-10 at 20 s, |e_w| in a
    # straight line on the log scale"
    assert main(["run", "--out", str(tmp_path / "paper"), "--no-replay", "--no-figures",
                 "--scenario_text", "{controller: !Tbz {refine: !NoRefine {}}}"]) == 0
    paper = json.loads((tmp_path / "paper" / "results.json").read_text())
    claimed = _claim(r"both keep falling, to (\S+) and (\S+) at 20 s", *pages)
    for key, value in zip(("e_w", "e_v"), claimed, strict=False):
        norm = np.linalg.norm(np.asarray(paper[key]), axis=1)
        assert abs(np.log(norm[-1] / value)) < np.log(1.15), (key, norm[-1])
    norm, t = np.linalg.norm(np.asarray(paper["e_w"]), axis=1), np.asarray(paper["t"])
    span = (t > 1.1) & (t < t[-1] - 0.1)
    fit = np.polyfit(t[span], np.log(norm[span]), 1)
    assert np.abs(np.log(norm[span]) - np.polyval(fit, t[span])).max() < 0.05


PROGRAM = re.compile(r"^(tbz-drake |\.venv/bin/|pip3? |python3? |make |apt-get |source |git )")
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*(\.[a-z]+)?$")  # SCENARIO.yaml, DIR, N, OLD.yaml


def shown_commands():
    """``(page, line, command)`` of every command the pages show: the ``$ `` lines and the
    command lines of plain code blocks, and inline code that starts with a program."""
    import json

    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    texts = [(p, p.read_text()) for p in pages if "_build" not in p.parts]
    for notebook in sorted((ROOT / "docs" / "tutorials").glob("*.ipynb")):
        cells = json.loads(notebook.read_text())["cells"]
        texts.append((notebook, "\n".join("".join(c["source"]) for c in cells
                                          if c["cell_type"] == "markdown")))
    for page, text in texts:
        in_block, language = False, ""
        text = re.sub(r" \\\n\s*", " ", text)  # a shell line continued with a backslash
        for number, line in enumerate(text.splitlines(), 1):
            if line.startswith("```"):
                in_block, language = not in_block, line[3:].strip()
                continue
            if in_block:
                command = line[2:] if line.startswith("$ ") else line
                if language == "" and PROGRAM.match(command):
                    yield page, number, command.split("  #")[0].strip()
                continue
            for span in re.findall(r"`([^`]+)`", line):
                if PROGRAM.match(span):
                    yield page, number, span.strip()


def test_every_command_the_pages_show_runs_as_written_from_a_fresh_clone():
    """After `make demo` or `make test` (which create .venv), each command runs as written from
    the clone's folder: no bare `tbz-drake` or `python`, and the files, modules, extras, make
    targets and options it names exist."""
    import importlib.util
    import shlex

    from tbz_drake.app.cli import build_parser

    makefile = (ROOT / "Makefile").read_text()
    pyproject = (ROOT / "pyproject.toml").read_text()
    section = pyproject.split("[project.optional-dependencies]")[1].split("\n[")[0]
    extras = set(re.findall(r"^(\w+) = \[", section, flags=re.M))
    assert {"klt", "dask", "fast", "docs", "notebook", "test"} <= extras
    checked = 0
    for page, number, command in shown_commands():
        where = f"{page.relative_to(ROOT)}:{number}: {command}"
        assert not re.match(r"(tbz-drake|pip3?|python3?) ", command), (
            f"{where}: write .venv/bin/{command.split()[0]} (nothing activates .venv)")
        words = shlex.split(command)
        synopsis = any(w == "..." or "..." in w or w.startswith("[") or "|" in w
                       or PLACEHOLDER.match(w) for w in words)
        if len(words) == 1 or (len(words) == 2
                               and words[1] in ("diagram", "sweep", "station", "upgrade")):
            continue  # the program's or a command's name in a sentence
        if words[0] == "make":
            assert re.search(rf"^{words[1]}:", makefile, flags=re.M), where
        elif words[0] == ".venv/bin/tbz-drake" and not synopsis:
            try:
                args = build_parser().parse_args(words[1:])
            except SystemExit as stop:
                if stop.code == 0 and ("--help" in words or "--version" in words):
                    continue
                raise AssertionError(f"{where}: the options do not parse") from None
            scenario = getattr(args, "scenario", None)
            if scenario and not scenario.startswith("out/"):  # out/ is what a run wrote
                assert (ROOT / scenario).is_file(), where
        elif words[0] == ".venv/bin/python" and not synopsis:
            if words[1] == "-m":
                assert importlib.util.find_spec(words[2].split()[0]) is not None, where
            else:
                assert (ROOT / words[1]).is_file(), where
        elif words[0] == ".venv/bin/pip":
            extra = re.search(r"\.\[(\w+)\]", command)
            assert extra and extra.group(1) in extras and "-e" in words, (
                f"{where}: the project is not on PyPI; install an extra with -e '.[name]'")
        checked += 1
    assert checked > 40
