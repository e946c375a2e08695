"""What ``tbz-drake run`` prints and writes: the summary of a run, and its output files
(``results.json``, ``timing.json``, the figures, the replay, the diagram's picture)."""

import json
import sys
from pathlib import Path

import numpy as np

from tbz_drake.app.figures import write_figures
from tbz_drake.app.pictures import render_camera_views, write_diagram_picture
from tbz_drake.app.replay import write_replay
from tbz_drake.builder import build_diagram
from tbz_drake.control.refine import STAGES
from tbz_drake.geometry import pose_error
from tbz_drake.scene import true_image_errors


def summary(results, scenario, wall):
    """The end-of-run table, as text."""
    final, truth = results["final"], results["truth"]
    rows = [("teacher", scenario.teacher.label), ("controller", scenario.controller.label),
            ("converged", f"{'yes' if final['converged'] else 'no'} ({final['reason']})"),
            ("final status", final["status"]),
            ("|e_w| at the end", f"{np.linalg.norm(final['e_w']):.2e} rad"),
            ("|e_v| at the end", f"{np.linalg.norm(final['e_v']):.2e}")]
    for k, error in enumerate(final["pixel_error"]):
        rows.append((f"pixel error, marker {k + 1}", f"{error:.3f} px"))
    rms = float(np.sqrt(np.mean(np.square(final["pixel_error"]))))
    best = truth["realizability_residual_px"]
    # The best is for the exact desired image; the run servoed to the recorded one, which
    # noise or a render's extraction can move. Compare like with like.
    exact = float(np.sqrt(np.mean(np.square(
        true_image_errors(scenario, np.asarray(results["q"])[-1:])))))
    ratio = f" ({exact / best:.3f} x the best)" if best > 1e-6 else ""
    if abs(exact - rms) < 5e-4:
        rows.append(("image error", f"{rms:.3f} px RMS{ratio}"))
    else:
        rows.append(("image error", f"{rms:.3f} px RMS against the recorded desired image"))
        rows.append(("exact image error", f"{exact:.3f} px RMS against the exact one{ratio}"))
    rows.append(("realizability residual", f"{best:.3f} px RMS (the best any pose can do)"))
    floor = truth.get("teach_floor_px")
    if floor is not None and floor > best + 1e-3:  # a noisy desired image
        expected = truth.get("teach_floor_predicted_px")
        rows.append(("teach floor", f"{floor:.3f} px RMS (the best with the recorded desired "
                                    "image" + (f"; {expected:.3f} expected for its noise"
                                               if expected else "") + ")"))
        rows.append(("image error / teach floor", f"{exact / floor:.3f}"))
    if "stage" in results:
        stage = np.asarray(results["stage"])
        image = stage == STAGES.index("image")
        since = (f"since {results['t'][int(np.argmax(image))]:.2f} s" if image.any()
                 else "never entered")
        rows.append(("precision stage", f"image law {since}"))
    if "z1_star_hat" in results:
        z, true = results["z1_star_hat"], truth["Z1_star"]
        rows.append(("Z1* estimate (adaptive)", f"{z[0]:.3f} -> {z[-1]:.3f} m (true {true:.3f} m,"
                                                f" {z[-1] / true - 1.0:+.1%})"))
    rows.append(("verdict (last second)", final.get("verdict", "")))
    if "X_WC_teach" in truth:
        distance, angle = pose_error(np.array(final["X_WC"]), np.array(truth["X_WC_teach"]))
        rows.append(("distance to the teach pose",
                     f"{1e3 * distance:.2f} mm, {np.degrees(angle):.3f} deg"))
    for name, spans in results["intervals"].items():
        rows.append((name.replace("_", " "),
                     ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in spans)))
    rows += [("beta0", f"{truth['beta0']:.3f}"), ("wall time", f"{wall:.2f} s"),
             ("real-time factor", f"{scenario.duration / wall:.1f}")]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"  {name:<{width}}  {value}" for name, value in rows)


def write_outputs(results, scenario, out, meshcat=None, figures=True, diagram=None):
    """Write everything a run produces into ``out``; returns the paths written.

    ``results`` is :func:`tbz_drake.simulation.simulate`'s dictionary (its ``wall_time_s`` goes to
    ``timing.json``, the rest to ``results.json``); ``meshcat`` a recorded instance for
    ``replay.html``; ``diagram`` the run's Diagram for ``diagram.svg`` (default: built again).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = dict(results)
    wall = results.pop("wall_time_s")
    written = [out / "results.json", out / "timing.json", out / "scenario.yaml"]
    written[0].write_text(json.dumps(results))
    if "provenance" in results:
        written[2].write_text(results["provenance"]["scenario_yaml"])
    else:
        written.pop()
    written[1].write_text(json.dumps({"wall_time_s": wall,
                                      "real_time_factor": scenario.duration / wall}))
    if figures:
        written += write_figures(results, scenario, out)
    if meshcat is not None:
        written.append(write_replay(meshcat, out / "replay.html"))
    if diagram is None:
        diagram = build_diagram(scenario).diagram
    picture, message = write_diagram_picture(diagram, out / "diagram.svg")
    written.append(picture)
    if message:
        print(f"tbz-drake: note: {message}", file=sys.stderr)
    if scenario.camera.renders and figures:
        q = np.asarray(results["q"])
        written.append(render_camera_views(scenario, q[0], q[-1], results["desired_pixels"],
                                           out / "camera_views.png"))
    return written
