"""The paper's figures for one run, from its ``results.json`` dictionary (matplotlib, Agg).

:func:`write_figures` writes, into a directory:

* ``fig3_rotation_error.png`` -- ``e_w`` (eq. 31): components, and ``|e_w|`` on a log scale;
* ``fig4_translation_error.png`` -- ``e_v`` (eq. 50), likewise; with ``depth_estimate:
  adaptive`` a third panel has the estimate ``Z1_star_hat`` against the true ``Z1*``;
* ``fig5_angular_velocity.png`` -- ``w_E`` (eq. 42) [rad/s];
* ``fig6_linear_velocity.png`` -- ``v_E`` (eq. 60) [m/s];
* ``fig7_image_error.png`` -- the pixel error of point 1, ``p_1 - p*_1`` [px];
* ``fig2_features.png`` -- (B) the initial and (C) the final features over the desired ones;
* ``image_trajectories.png`` -- every marker's path in the image, from start to end;
* ``camera_path_3d.png`` -- the camera's path in the world, against the teach pose (TBS) or
  the pose that best reproduces the zoomed image (TBZ; the loop's equilibrium is not that
  pose, docs/design.md section 5).
"""

import os
import textwrap
from pathlib import Path

import matplotlib

if not os.environ.get("MPLBACKEND"):  # a notebook's inline backend (or the user's) is kept
    matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from tbz_drake.control.refine import STAGES
from tbz_drake.scene import marker_positions, onboard_camera_pose
from tbz_drake.vision.camera import project_points

COMPONENTS = ("x", "y", "z")
MARKER_COLORS = ("tab:red", "tab:green", "tab:blue", "goldenrod")


#: [px] the least room a title keeps from the figure's left and right edges.
TITLE_MARGIN = 4.0


def fit_titles(fig):
    """Wrap the figure's title and its axes' titles, where one drawn on one line would run past
    the figure's left or right edge, onto as many lines as it needs; then lay the figure out
    again. Returns whether any was wrapped."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width = fig.bbox.width - 2.0 * TITLE_MARGIN
    wrapped = False
    for text in [fig._suptitle] + [ax.title for ax in fig.axes]:
        if text is None or not text.get_text():
            continue
        box = text.get_window_extent(renderer)
        if box.x0 >= TITLE_MARGIN and box.x1 <= fig.bbox.width - TITLE_MARGIN:
            continue
        line = text.get_text().replace("\n", " ")
        chars = max(12, int(len(line) * width / box.width * 0.95))
        text.set_text("\n".join(textwrap.wrap(line, chars)))
        wrapped = True
    if wrapped:
        fig.tight_layout()
    return wrapped


def save_figure(fig, path):
    """Write ``fig`` as a PNG whose ``Title`` text chunk holds its titles, so that a reader (or a
    test) can tell which run a picture came from without looking at it; titles too wide for the
    figure are wrapped first (:func:`fit_titles`)."""
    titles = [fig.get_suptitle()] + [ax.get_title() for ax in fig.axes]
    fit_titles(fig)
    fig.savefig(path, dpi=110, metadata={"Title": " | ".join(t for t in titles if t)})


def _log_ticks(ax, values):
    """Label enough ticks of a log axis to read it: every decade over a wide range, and 2x, 5x
    or every multiple over a narrow one."""
    values = values[np.isfinite(values) & (values > 0)]
    if values.size == 0:
        return
    decades = np.log10(values.max() / values.min())
    subs = ((1.0,) if decades > 5 else (1.0, 2.0, 5.0) if decades > 1.5
            else (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0))
    ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=subs))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:.3g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _time_plot(path, t, series, title, ylabel, labels, log_norm=True, teach_end=None,
               image_stage=None, depth=None):
    series = np.asarray(series, dtype=float)
    panels = (2 if log_norm else 1) + (depth is not None)
    fig, axes = plt.subplots(panels, 1, figsize=(7, 2.6 * panels + 0.6), sharex=True,
                             squeeze=False)
    if teach_end:
        for ax in axes[:, 0]:
            ax.axvspan(0.0, teach_end, color="0.9", zorder=0)
        axes[0, 0].text(0.5 * teach_end, 1.0, "teach", transform=axes[0, 0].get_xaxis_transform(),
                        ha="center", va="bottom", fontsize=8, color="0.4")
    if image_stage is not None:  # the precision stage's hand-over (refine: image)
        for ax in axes[:, 0]:
            ax.axvline(image_stage, color="tab:purple", lw=0.9, ls="--", zorder=0)
        axes[0, 0].text(image_stage, 1.0, " image law", transform=axes[0, 0].get_xaxis_transform(),
                        ha="left", va="bottom", fontsize=8, color="tab:purple")
    ax = axes[0, 0]
    for k, label in enumerate(labels):
        ax.plot(t, series[:, k], label=label, lw=1.2)
    ax.set_ylabel(ylabel)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.legend(loc="upper right", fontsize=8, ncol=len(labels))
    ax.grid(alpha=0.3)
    if log_norm:
        norm = np.linalg.norm(series, axis=1)
        ax = axes[1, 0]
        positive = norm > 0
        ax.semilogy(np.asarray(t)[positive], norm[positive], color="k", lw=1.2)
        ax.set_ylabel(f"|{ylabel.split(' ')[0]}| (log)")
        ax.grid(alpha=0.3, which="both")
        _log_ticks(ax, norm[positive])
        if image_stage is not None and positive.any():
            # The precision stage lands at the best image, where this error is not zero.
            level = norm[-1]
            ax.axhline(level, color="tab:purple", lw=0.8, ls=":")
            ax.text(0.99, level, f"held at {level:.2g}: the best image, not zero error ",
                    transform=ax.get_yaxis_transform(), ha="right", va="bottom", fontsize=8,
                    color="tab:purple")
    if depth is not None:  # the adaptive estimate of Z1* (depth_estimate: adaptive)
        estimate, truth = depth
        ax = axes[-1, 0]
        ax.plot(t, estimate, color="tab:orange", lw=1.2, label="Z1* estimate")
        ax.axhline(truth, color="k", lw=0.9, ls="--", label=f"true Z1* = {truth:.3f} m")
        ax.set_ylabel("Z1* [m]")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def _image_axes(ax, width, height, title):
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)  # image rows grow downwards
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")
    ax.grid(alpha=0.3)


def _features_at(results, scenario, q):
    X_WC = onboard_camera_pose(scenario, q)
    return project_points(marker_positions(scenario), X_WC, scenario.A.matrix())[0]


def write_figures(results, scenario, out_dir):
    """Write the figures listed in the module docstring; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = np.asarray(results["t"], dtype=float)
    paths = []

    def add(name):
        paths.append(out / name)
        return out / name

    mode = f"{scenario.teacher.label}, {scenario.controller.label}"
    # Shade the teach phase: until the desired image is held the controllers output zero.
    waiting = results.get("intervals", {}).get("waiting_for_desired_image", [])
    teach = waiting[0][1] if waiting and waiting[0][0] == 0.0 and waiting[0][1] > 0.1 else None
    stage = np.asarray(results.get("stage", []), dtype=float)
    image = stage == STAGES.index("image")
    image_stage = float(np.asarray(t)[np.argmax(image)]) if image.any() else None
    marks = dict(teach_end=teach, image_stage=image_stage)
    _time_plot(add("fig3_rotation_error.png"), t, results["e_w"],
               f"Fig. 3: rotation error e_w ({mode})", "e_w [rad]",
               [f"e_w{c}" for c in COMPONENTS], **marks)
    depth = None
    if "z1_star_hat" in results:
        depth = (np.asarray(results["z1_star_hat"], dtype=float), results["truth"]["Z1_star"])
    _time_plot(add("fig4_translation_error.png"), t, results["e_v"],
               f"Fig. 4: translation error e_v ({mode})", "e_v [-]",
               [f"e_v{c}" for c in COMPONENTS], depth=depth, **marks)
    _time_plot(add("fig5_angular_velocity.png"), t, results["w_E"],
               f"Fig. 5: angular velocity of the end effector, w_E ({mode})", "w_E [rad/s]",
               [f"w{c}" for c in COMPONENTS], log_norm=False, **marks)
    _time_plot(add("fig6_linear_velocity.png"), t, results["v_E"],
               f"Fig. 6: linear velocity of the end effector, v_E ({mode})", "v_E [m/s]",
               [f"v{c}" for c in COMPONENTS], log_norm=False, **marks)
    _time_plot(add("fig7_image_error.png"), t, results["e_p"],
               f"Fig. 7: image error of point 1, p1 - p1* ({mode})", "e_p [px]",
               ["u", "v"], **marks)

    q = np.asarray(results["q"], dtype=float)
    desired = np.asarray(results["desired_pixels"], dtype=float)
    width, height = scenario.image_width, scenario.image_height
    start, end = _features_at(results, scenario, q[0]), _features_at(results, scenario, q[-1])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, current, label in ((axes[0], start, "B: initial"), (axes[1], end, "C: final")):
        _image_axes(ax, width, height, f"Fig. 2{label} features (o) and desired (+)")
        for k, color in enumerate(MARKER_COLORS[:len(current)] if len(current) <= 4
                                  else ["k"] * len(current)):
            ax.plot(*current[k], "o", mfc="none", color=color, ms=9)
            ax.plot(*desired[k], "+", color=color, ms=11, mew=1.5)
    fig.suptitle(f"Fig. 2 ({mode})")
    fig.tight_layout()
    save_figure(fig, add("fig2_features.png"))
    plt.close(fig)

    every = max(1, len(q) // 200)
    tracks = np.array([_features_at(results, scenario, qk) for qk in q[::every]])
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    _image_axes(ax, width, height,
                f"Image-plane trajectories ({mode}):\nstart (o), end (x), desired (+)")
    for k in range(tracks.shape[1]):
        color = MARKER_COLORS[k] if tracks.shape[1] <= 4 else "k"
        ax.plot(tracks[:, k, 0], tracks[:, k, 1], color=color, lw=1.2,
                label=f"marker {k + 1}")
        ax.plot(*tracks[0, k], "o", color=color)
        ax.plot(*tracks[-1, k], "x", color=color, ms=8)
        ax.plot(*desired[k], "+", color="k", ms=12, mew=1.5)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    save_figure(fig, add("image_trajectories.png"))
    plt.close(fig)

    positions = np.array([onboard_camera_pose(scenario, qk)[:3, 3] for qk in q[::every]])
    goal = np.asarray(results["truth"]["X_WC_desired"], dtype=float)
    fig = plt.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*positions.T, color="tab:blue", lw=1.5, label="camera path")
    ax.scatter(*positions[0], color="tab:blue", marker="o", s=30, label="start")
    ax.scatter(*positions[-1], color="tab:blue", marker="x", s=50, label="end")
    goal_label = scenario.teacher.goal_label
    ax.scatter(*goal[:3, 3], color="tab:red", marker="*", s=120, label=goal_label)
    p_WM = marker_positions(scenario)
    ax.scatter(*p_WM.T, color="k", s=12, label="markers")
    scale = 0.08
    for X, color in ((onboard_camera_pose(scenario, q[-1]), "tab:blue"), (goal, "tab:red")):
        ax.quiver(*X[:3, 3], *(scale * X[:3, 2]), color=color, lw=1.5)  # optical axes
    points = np.vstack([positions, p_WM, goal[:3, 3]])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    half = 0.55 * np.ptp(points, axis=0).max()
    for axis, c in zip("xyz", centre, strict=False):  # a cube: equal scales on all three axes
        getattr(ax, f"set_{axis}lim")(c - half, c + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"Camera path ({mode}; arrows: optical axes at the end and the goal)",
                 fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    save_figure(fig, add("camera_path_3d.png"))
    plt.close(fig)
    return paths
