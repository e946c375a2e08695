"""Pictures of a run besides the figures: the wired Diagram and the rendered camera views."""

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from tbz_drake.app.figures import MARKER_COLORS, plt
from tbz_drake.scene import onboard_camera_pose
from tbz_drake.systems.rendered_camera import render_image

_EDGE = re.compile(r"^\S+ -> \S+")


def _natural(line):
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", line)]


#: Drake's node for an LCM bus: ``drakelcminterface`` and the bus's address in memory.
_LCM_BUS = re.compile(r"drakelcminterface(\d+)")


def canonical_dot(source):
    """``source`` (a ``GetGraphvizString``) with each run of edge lines in a fixed order.

    Drake lists a diagram's connections in the order of their ports' addresses in memory, which
    changes from one process to the next; sorting them makes the same Diagram give the same
    DOT, and so the same SVG, every time. An LCM subscriber draws its bus as a node named by the
    bus's address; each bus is named by its order of appearance instead.
    """
    buses = {}
    source = _LCM_BUS.sub(
        lambda m: f"drakelcminterface{buses.setdefault(m.group(1), len(buses) + 1)}", source)
    lines, out, edges = source.splitlines(), [], []
    for line in lines:
        if _EDGE.match(line):
            edges.append(line)
            continue
        out += sorted(edges, key=_natural)
        edges = []
        out.append(line)
    out += sorted(edges, key=_natural)
    return "\n".join(out) + ("\n" if source.endswith("\n") else "")


def write_diagram_picture(diagram, path, max_depth=1):
    """Write ``diagram``'s ``GetGraphvizString`` as SVG with Graphviz ``dot``.

    ``path`` names the ``.svg``. Without ``dot`` on the PATH the DOT source is written beside
    it (``.dot``) instead. Returns ``(written path, message or None)``. The same Diagram gives
    the same bytes (:func:`canonical_dot`).
    """
    path = Path(path)
    source = canonical_dot(diagram.GetGraphvizString(max_depth=max_depth))
    dot = shutil.which("dot")
    if dot is None:
        fallback = path.with_suffix(".dot")
        fallback.write_text(source)
        return fallback, ("Graphviz 'dot' was not found, so the diagram is written as DOT "
                          f"source ({fallback.name}); install graphviz (apt-get install "
                          "graphviz) for the SVG")
    result = subprocess.run([dot, "-Tsvg"], input=source, capture_output=True, text=True,
                            timeout=120, check=False)
    if result.returncode != 0:
        fallback = path.with_suffix(".dot")
        fallback.write_text(source)
        return fallback, f"dot failed ({result.stderr.strip()[:200]}); wrote {fallback.name}"
    path.write_text(result.stdout)
    return path, None


def render_camera_views(scenario, q_start, q_end, p_star, path):
    """``camera_views.png``: the rendered on-board view at the start, the teacher's view (the
    fixed camera after zooming, or the on-board camera at the teach pose), and the on-board
    view at the end, each with the extracted features (o) and the desired ones (+)."""
    s = scenario
    builder = DiagramBuilder()
    scene = s.arm.make_scene(builder, s)
    s.camera.prepare(scene.scene_graph)
    scene_graph = scene.scene_graph
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    A = s.A.matrix()
    detect = s.target.detector()

    def view(q, X_WC, A_view):
        scene.set_positions(context, q)
        query = scene_graph.get_query_output_port().Eval(
            scene_graph.GetMyContextFromRoot(context))
        image = render_image(query, A_view, X_WC, s.image_width, s.image_height,
                             s.camera.supersample)
        return image, detect(image).pixels

    teach = s.teacher.teach_view(s)
    desired_title = f"{teach.description} (desired image)"
    # The arm where the teacher had it (teach by showing), else at the start.
    q_teach = next(iter(s.teacher.arm_poses(s).values()), q_start)
    desired = view(q_teach, teach.X_WC, teach.A)
    panels = [("on-board camera at the start", view(q_start, onboard_camera_pose(s, q_start), A)),
              (desired_title, desired),
              ("on-board camera at the end", view(q_end, onboard_camera_pose(s, q_end), A))]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.7))
    p_star = np.asarray(p_star, dtype=float).reshape(-1, 2)
    for ax, (title, (image, features)) in zip(axes, panels, strict=False):
        ax.imshow(image[..., :3], extent=(0, s.image_width, s.image_height, 0))
        for k, _color in enumerate(MARKER_COLORS[:len(p_star)]):
            if np.all(np.isfinite(features[k])):
                ax.plot(*features[k], "o", mfc="none", color="k", ms=10, mew=1.2)
            ax.plot(*p_star[k], "+", color="k", ms=12, mew=1.5)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("u [px]")
    axes[0].set_ylabel("v [px]")
    fig.suptitle("Rendered camera views: extracted features (o), desired features (+)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)
