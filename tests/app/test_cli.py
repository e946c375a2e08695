"""The main job as a user meets it: ``tbz-drake run`` and its outputs, ``tbz-drake diagram``,
and the replay page in a real browser (headless Chromium)."""

import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from tbz_drake.app.cli import main
from tbz_drake.scenario import load_scenario

FIGURES = ("fig2_features.png", "fig3_rotation_error.png", "fig4_translation_error.png",
           "fig5_angular_velocity.png", "fig6_linear_velocity.png", "fig7_image_error.png",
           "image_trajectories.png", "camera_path_3d.png")
SERIES = ("t", "e_w", "e_v", "e_p", "w_E", "v_E", "q", "qdot", "stage",  # the precision stage
          "features_in_use", "mapper_bound")
FINAL = ("X_WC", "pixel_error", "e_w", "e_v", "converged", "verdict", "status", "reason",
         "interrupted", "stopped")
TRUTH = ("A", "A_hat", "X_EC", "X_EC_hat", "X_W_teacher", "A_teacher", "p_W_markers",
         "X_WC_initial", "X_WC_desired", "Z1_star_hat", "beta0",
         "realizability_residual_px", "Z1_star")


@pytest.fixture(scope="module")
def tbz_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tbz")
    code = main(["run", "--scenario_text", "{duration: 3.0}", "--out", str(out)])
    return code, out


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path.name
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_run_writes_every_output(tbz_run):
    code, out = tbz_run
    assert code == 1  # 3 s is too short to converge: the exit status says so
    for name in FIGURES:
        width, height = png_size(out / name)
        assert width >= 500 and height >= 300, name
    html = (out / "replay.html").read_text()
    assert len(html) > 100_000 and "<script" in html and "src=\"http" not in html
    svg = (out / "diagram.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "name=controller<" in svg
    timing = json.loads((out / "timing.json").read_text())
    assert timing["wall_time_s"] > 0 and timing["real_time_factor"] > 0
    assert not (out / "camera_views.png").exists()  # ideal cameras


def test_results_json_has_every_key_of_the_contract(tbz_run):
    _, out = tbz_run
    results = json.loads((out / "results.json").read_text())
    assert set(results) == set(SERIES) | {"desired_pixels", "intervals", "final", "truth",
                                          "provenance", "mapper_bound_frames"}
    assert set(results["mapper_bound_frames"]) == {"position", "velocity", "acceleration",
                                                   "visibility"}
    assert set(results["provenance"]) == {"scenario_yaml", "command", "version", "git_commit",
                                          "git_dirty", "drake", "numpy", "seed"}
    n = len(results["t"])
    for key in SERIES:
        assert len(results[key]) == n, key
    assert set(results["final"]) == set(FINAL)
    assert set(TRUTH) <= set(results["truth"])
    assert np.array(results["final"]["X_WC"]).shape == (4, 4)
    assert np.array(results["desired_pixels"]).shape == (4, 2)
    assert results["intervals"]["waiting_for_desired_image"][0][0] == 0.0


def test_the_run_prints_progress_and_a_summary_table(capsys, tmp_path):
    main(["run", "--scenario_text", "{teacher: !Showing {}, duration: 1.0}", "--out", str(tmp_path),
          "--no-replay", "--no-figures"])
    captured = capsys.readouterr()
    assert "simulated 1.00 / 1.00 s" in captured.err
    assert "teach by showing" in captured.out and "TBZ with the precision stage" in captured.out
    for row in ("converged", "|e_w| at the end", "|e_v| at the end", "pixel error, marker 4",
                "realizability residual", "beta0", "wall time", "real-time factor"):
        assert row in captured.out, row
    assert f"wrote into {tmp_path}/" in captured.out


def test_rendered_runs_also_write_the_camera_views(tmp_path):
    code = main(["run", "--scenario_text", "{duration: 1.5}", "--camera", "rendered",
                 "--out", str(tmp_path), "--no-replay"])
    assert code == 1
    width, height = png_size(tmp_path / "camera_views.png")
    assert width > 2 * height


def test_diagram_writes_svg_beside_the_scenario_or_dot_without_graphviz(tmp_path, monkeypatch,
                                                                        capsys):
    scenario = tmp_path / "scene.yaml"
    scenario.write_text("teacher: !Showing {}\n")
    assert main(["diagram", str(scenario)]) == 0
    assert "teach_camera" in (tmp_path / "scene.svg").read_text()
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no `dot` on the PATH
    assert main(["diagram", str(scenario), "--out", str(tmp_path / "other.svg")]) == 0
    assert (tmp_path / "other.dot").read_text().startswith("digraph")
    assert "install graphviz" in capsys.readouterr().err


def test_diagram_without_a_file_draws_the_default_scenario_and_version_is_printed(
        tmp_path, monkeypatch, capsys):
    import importlib.metadata

    import tbz_drake

    monkeypatch.chdir(tmp_path)
    assert main(["diagram"]) == 0
    assert "fixed_camera" in (tmp_path / "diagram.svg").read_text()  # teach by zooming
    capsys.readouterr()
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == (
        f"tbz-drake {tbz_drake.__version__} (drake {importlib.metadata.version('drake')})")


@pytest.mark.slow  # every diagram built and drawn twice, about 20 s
def test_the_committed_diagram_pictures_are_current_and_drawn_the_same_every_time(tmp_path):
    """``tbz-drake diagram`` on a shipped scenario writes the committed SVG byte for byte, in
    fresh processes with different hash seeds (so running it leaves git status clean)."""
    import os
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    scenarios = sorted((root / "diagrams").glob("*.yaml"))
    assert len(scenarios) >= 5
    jobs = []
    for k, yaml_path in enumerate(scenarios):
        assert yaml_path.with_suffix(".svg").is_file(), f"run: tbz-drake diagram {yaml_path}"
        out = tmp_path / yaml_path.with_suffix(".svg").name
        env = {**os.environ, "PYTHONHASHSEED": str(k + 1)}
        jobs.append((yaml_path, out, subprocess.Popen(
            [sys.executable, "-m", "tbz_drake.app.cli", "diagram", str(yaml_path), "--out",
             str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)))
    for yaml_path, out, job in jobs:
        _, err = job.communicate(timeout=300)
        assert job.returncode == 0, err.decode()[-2000:]
        assert out.read_bytes() == yaml_path.with_suffix(".svg").read_bytes(), (
            f"{yaml_path.name}: the committed SVG is stale or the picture is not deterministic;"
            f" run: tbz-drake diagram diagrams/{yaml_path.name}")


PROBE = """<script>
window.__errors = [];
window.addEventListener('error', function (e) { window.__errors.push('error: ' + e.message); });
window.addEventListener('unhandledrejection',
                        function (e) { window.__errors.push('rejection: ' + e.reason); });
var __ce = console.error;
console.error = function () {
  window.__errors.push('console.error: ' + Array.from(arguments).join(' '));
  __ce.apply(console, arguments);
};
window.addEventListener('load', function () { setTimeout(function () {
  var canvases = document.getElementsByTagName('canvas'), webgl = false;
  for (var i = 0; i < canvases.length; i++) {
    if (canvases[i].getContext('webgl2') || canvases[i].getContext('webgl')) webgl = true;
  }
  var out = document.createElement('pre');
  out.id = 'tbz-probe';
  out.textContent = JSON.stringify({loaded: true, canvases: canvases.length, webgl: webgl,
                                    errors: window.__errors});
  document.body.appendChild(out);
}, 1500); });
</script>"""


def test_the_replay_page_works_in_headless_chromium(tbz_run, tmp_path):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    assert browser, "chromium not found: apt-get install chromium (.ci/run installs it)"
    _, out = tbz_run
    html = (out / "replay.html").read_text()
    head = html.index("<head>") + len("<head>")
    # The page as written, with a probe first in <head> that records errors and the canvas.
    page = tmp_path / "replay_probe.html"
    page.write_text(html[:head] + PROBE + html[head:])
    result = subprocess.run(
        [browser, "--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--virtual-time-budget=5000", "--dump-dom",
         page.as_uri()], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    start = result.stdout.index('<pre id="tbz-probe">') + len('<pre id="tbz-probe">')
    probe = json.loads(result.stdout[start:result.stdout.index("</pre>", start)])
    assert probe["loaded"] and probe["canvases"] >= 1 and probe["webgl"], probe
    assert probe["errors"] == [], probe["errors"]


def test_meshcat_shows_the_run_live_and_prints_its_url(tmp_path, capsys):
    code = main(["run", "--meshcat", "--scenario_text", "{teacher: !Showing {}, duration: 0.5}",
                 "--no-figures", "--out", str(tmp_path)])
    assert code in (0, 1)
    out = capsys.readouterr().out
    assert re.search(r"Meshcat: open http://localhost:\d+ to watch the run live", out)
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["real_time_factor"] < 1.5  # paced to real time
    assert (tmp_path / "replay.html").stat().st_size > 100_000


def test_upgrade_prints_an_old_scenario_in_the_new_form(tmp_path, capsys):
    old = tmp_path / "old.yaml"
    old.write_text("# A teach-by-showing run with IBVS.\nmode: tbs\ncontroller: ibvs\n"
                   "baseline_gain: 0.8\nnoise_px: 0.5\nduration: 5.0\n")
    assert main(["run", str(old)]) == 2
    assert "mode: the old flat form; write teacher: !Showing {}" in capsys.readouterr().err
    assert main(["upgrade", str(old)]) == 0
    printed = capsys.readouterr().out
    assert printed == ("# A teach-by-showing run with IBVS.\nteacher: !Showing {}\n"
                       "camera: !Ideal {noise_px: 0.5}\ncontroller: !Ibvs {gain: 0.8}\n"
                       "duration: 5.0\n")
    new = tmp_path / "new.yaml"
    new.write_text(printed)
    s = load_scenario(new)
    assert (s.controller.gain, s.camera.noise_px, s.duration) == (0.8, 0.5, 5.0)
    assert main(["upgrade", str(new)]) == 0  # already new: printed as it is
    captured = capsys.readouterr()
    assert captured.out == printed and "already in the new form" in captured.err


@pytest.mark.parametrize("old, kept, named", [
    ("mode: tbs\nnoise_px: 0.5\nfeatures: klt\n", ["teacher: !Showing {}",
                                                  "camera: !Ideal {noise_px: 0.5}"],
     ["features: klt has no place in the new form: only a rendered camera"]),
    ("camera: rendered\nfeatures: klt\nnoise_px: 0.5\n",
     ["camera: !Rendered {extractor: !Klt {}}"],
     ["noise_px: 0.5 has no place in the new form: a rendered camera"]),
    ("mode: tbz\ncontroller: ibvs\ngains: {lambda_w: 2.0}\nq_teach: [0, 0, 0, 0, 0, 0, 0]\n"
     "baseline_gain: 0.5\n", ["controller: !Ibvs {gain: 0.5}"],
     ["gains: {lambda_w: 2.0} has no place in the new form: only the TBZ controller",
      "q_teach: [0, 0, 0, 0, 0, 0, 0] has no place in the new form: only teach by showing"])])
def test_upgrade_keeps_every_value_or_names_it_and_fails(tmp_path, capsys, old, kept, named):
    path = tmp_path / "old.yaml"
    path.write_text(old)
    assert main(["upgrade", str(path)]) == 1
    captured = capsys.readouterr()
    assert all(line in captured.out for line in kept), captured.out
    for line in named:
        assert f"tbz-drake: upgrade: {line}" in captured.err, captured.err
    assert f"{len(named)} key(s) left out" in captured.err
    assert main(["upgrade", str(path), "--drop-unused"]) == 0
    err = capsys.readouterr().err
    assert all(f"tbz-drake: upgrade: {line}" in err for line in named) and "left out" not in err



def test_a_run_again_from_its_scenario_yaml_gives_the_same_results_json(tmp_path):
    first, again = tmp_path / "first", tmp_path / "again"
    text = "{teacher: !Showing {}, camera: !Ideal {noise_px: 0.5, seed: 4}, duration: 2.5}"
    assert main(["run", "--scenario_text", text, "--out", str(first), "--no-replay",
                 "--no-figures"]) in (0, 1)
    results = json.loads((first / "results.json").read_text())
    provenance = results["provenance"]
    assert provenance["scenario_yaml"] == (first / "scenario.yaml").read_text()
    assert provenance["drake"] and provenance["numpy"] and provenance["version"]
    assert provenance["seed"] == 4 and "--scenario_text" in provenance["command"]
    main(["run", str(first / "scenario.yaml"), "--out", str(again), "--no-replay",
          "--no-figures"])
    rerun = json.loads((again / "results.json").read_text())
    assert rerun["provenance"].pop("command") != results["provenance"].pop("command")
    assert json.dumps(rerun) == json.dumps(results)  # to the byte, but the command line
    # A results.json runs again too: its provenance holds the scenario.
    from_results = tmp_path / "from_results"
    main(["run", str(first / "results.json"), "--out", str(from_results), "--no-replay",
          "--no-figures"])
    assert (from_results / "scenario.yaml").read_text() == provenance["scenario_yaml"]


def interrupt_after(args, seconds, signum, tmp_path, until=None):
    """Run ``tbz-drake args`` in a process of its own and send it ``signum`` after ``seconds``
    (or once ``until()`` is true); its return code and stderr."""
    import sys
    import time

    process = subprocess.Popen([sys.executable, "-m", "tbz_drake.app.cli", *args],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    start = time.time()
    while time.time() < deadline:
        if until is not None and until():
            break
        if until is None and time.time() - start > seconds:
            break
        if process.poll() is not None:
            break
        time.sleep(0.2)
    process.send_signal(signum)
    _, err = process.communicate(timeout=120)
    return process.returncode, [line for line in err.splitlines()
                                if not line.strip().startswith(("simulated", "runs"))]


@pytest.mark.parametrize("name, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_on_a_run_writes_what_ran_and_exits_in_one_line(tmp_path, name, code):
    import signal as signals

    out = tmp_path / "run"
    returned, err = interrupt_after(["run", "--scenario_text", "{duration: 200}", "--out",
                                     str(out), "--no-replay", "--no-figures"], 8.0,
                                    getattr(signals, name), tmp_path)
    assert returned == code, err
    assert len(err) == 1 and err[0].startswith(f"tbz-drake: interrupted by {name} at "), err
    results = json.loads((out / "results.json").read_text())
    assert results["final"]["interrupted"] == name and not results["final"]["converged"]
    assert 0.0 < results["t"][-1] < 200.0


def test_every_figure_title_names_the_teacher_and_the_controller(tmp_path):
    from PIL import Image

    main(["run", "--scenario_text", "{controller: !Ibvs {}, duration: 1.0}", "--out",
          str(tmp_path), "--no-replay"])
    pictures = sorted(tmp_path.glob("*.png"))
    assert len(pictures) >= 8
    for picture in pictures:
        with Image.open(picture) as image:
            title = image.text.get("Title", "")
        assert "teach by zooming, IBVS" in title, (picture.name, title)


def test_the_help_is_plain_text_and_every_option_says_what_it_takes(capsys):
    import argparse

    from tbz_drake.app.cli import build_parser
    from tbz_drake.controllers import controller_variants

    with pytest.raises(SystemExit):
        main(["--help"])
    top = capsys.readouterr().out
    for markup in ("``", ":mod:", ":class:", ":func:"):
        assert markup not in top, markup
    assert all(command in top for command in ("run", "diagram", "sweep", "upgrade"))
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    sweep = " ".join(capsys.readouterr().out.split())
    for name in controller_variants():
        assert f" {name}," in sweep or f" {name} " in sweep, name
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command, sub in commands.choices.items():
        assert sub.description, command
        for action in sub._actions:
            assert action.help, f"tbz-drake {command} {action.option_strings or action.dest}"


def test_the_command_line_page_covers_every_command_and_option():
    import argparse
    from pathlib import Path

    from tbz_drake.app.cli import build_parser

    page = (Path(__file__).resolve().parents[2] / "docs" / "cli.md").read_text()
    commands = next(a for a in build_parser()._actions
                    if isinstance(a, argparse._SubParsersAction))
    for command, sub in commands.choices.items():
        assert f".venv/bin/tbz-drake {command}" in page, command
        for action in sub._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help"):
                    assert f"`{option}" in page or f"[{option}" in page, f"{command} {option}"
