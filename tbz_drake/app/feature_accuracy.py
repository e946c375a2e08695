"""How well rendered-and-extracted features match the ideal projection of the marker centres.

    python -m tbz_drake.app.feature_accuracy [--supersample 1] [--poses 48] [--target grid]

renders the target from poses square-on, tilted up to 40 deg, near the image border and at
several distances, with the paper's on-board intrinsics both skewed (phi = 1.53) and
skew-free, extracts the markers (:func:`~tbz_drake.vision.markers.extract_markers`, or with
``--target grid`` the 16-disc target's :class:`~tbz_drake.vision.grid.GridMarkerDetector`,
a fresh one each pose, so every pose is a first frame) and prints
the RMS error, the bias (mean error) and the size of the perspective correction. The figures
of docs/cameras.md come from this command; tests/test_rendered.py asserts the same bounds on
fewer poses.
"""

import argparse
import typing

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from tbz_drake.geometry import look_at
from tbz_drake.scenario import Scenario
from tbz_drake.scene import add_scene
from tbz_drake.systems import add_renderer
from tbz_drake.systems.rendered_camera import render_image
from tbz_drake.targets import TargetChoice
from tbz_drake.vision.camera import intrinsic_matrix, project_points

#: The arm folded back behind its base, out of every view of the target.
ARM_AWAY = [np.pi, 0.0, 0.0, -0.3, 0.0, 0.0, 0.0]


#: ``--target`` names -> the target plates with discs of their own to render.
TARGETS = {cls.__name__.lower(): cls for cls in typing.get_args(TargetChoice)
           if cls().detector() is not None}


def target_scenario(target):
    """The default scenario with the plate ``target`` (a name of :data:`TARGETS`)."""
    return Scenario(target=TARGETS[target]()).check()


def accuracy_poses(count, seed=0, width=640, height=480, A=None, target="discs"):
    """``count`` camera poses ``X_WC`` that see every marker of the ``target``'s plate: a
    quarter square-on, a quarter tilted 30-40 deg, a quarter with a marker within 40 px of the
    image border, the rest random; distances 0.3-1.0 m."""
    s = target_scenario(target)
    A = s.A.matrix() if A is None else A
    centre = np.asarray(s.X_WT.xyz, dtype=float)
    p_WM = np.asarray(s.target.markers_T) + centre
    rng = np.random.default_rng(seed)
    kinds = ["square", "tilted", "border", "random"]
    poses, tries = [], 0
    while len(poses) < count:
        tries += 1
        if tries > 200 * count:
            raise RuntimeError("could not find enough poses that see every marker")
        kind = kinds[len(poses) % 4]
        distance = rng.uniform(0.3, 1.0)
        tilt = {"square": 0.0, "tilted": rng.uniform(30.0, 40.0)}.get(kind, rng.uniform(0, 40))
        azimuth = rng.uniform(0.0, 2 * np.pi)
        t = np.radians(tilt)
        eye = centre + distance * np.array([np.sin(t) * np.cos(azimuth),
                                            np.sin(t) * np.sin(azimuth), np.cos(t)])
        spread = 0.25 * distance if kind == "border" else 0.04
        aim = centre + np.r_[rng.uniform(-spread, spread, 2), 0.0]
        up = rng.normal(size=3)
        X_WC = look_at(eye, aim, up_W=up)
        uv = project_points(p_WM, X_WC, A)[0]
        margin = np.min(np.c_[uv, [width, height] - uv])
        # Keep a disc radius (about 0.012 m at this distance) clear of the border.
        radius_px = 0.012 * A[0, 0] / distance * 1.5
        if margin < radius_px + 3:
            continue
        if kind == "border" and margin > radius_px + 40:
            continue
        poses.append(X_WC)
    return poses


class TargetRenderer:
    """Renders the default scenario's scene (arm folded away) from any camera pose, with the
    ``target`` plate (``Scenario.target``)."""

    def __init__(self, backend="", target="discs"):
        builder = DiagramBuilder()
        self.target = target
        scene = add_scene(builder, target_scenario(target))
        self.plant, self.scene_graph, arm = scene.plant, scene.scene_graph, scene.arm
        add_renderer(self.scene_graph, backend)
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant.SetPositions(self.plant.GetMyContextFromRoot(self.context), arm, ARM_AWAY)
        self.query = self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(self.context))

    def render(self, X_WC, A, width=640, height=480, supersample=1):
        """The (height, width, 4) uint8 image of the skewed camera ``A`` at ``X_WC``."""
        return render_image(self.query, A, X_WC, width, height, supersample)


def measure(poses, A, renderer, supersample=1):
    """Errors of the extracted centres against the ideal projection over ``poses``.

    Returns a dict: ``errors`` (M, 2) of every valid marker, ``raw_errors`` (M, 2) before the
    perspective correction, ``valid_fraction``, ``rms``, ``bias`` (2,), ``raw_rms``,
    ``max_correction`` [px].
    """
    s = target_scenario(renderer.target)
    p_WM = np.asarray(s.target.markers_T) + np.asarray(s.X_WT.xyz, dtype=float)
    detect = s.target.detector()
    errors, raw, valid, corrections = [], [], 0, []
    for X_WC in poses:
        image = renderer.render(X_WC, A, supersample=supersample)
        det = detect(image)
        truth = project_points(p_WM, X_WC, A)[0]
        ok = det.valid
        valid += ok.sum()
        errors.append(det.pixels[ok] - truth[ok])
        raw.append(det.ellipse_centres[ok] - truth[ok])
        corrections.append(np.linalg.norm(det.pixels[ok] - det.ellipse_centres[ok], axis=1))
    errors, raw = np.concatenate(errors), np.concatenate(raw)
    return {
        "errors": errors, "raw_errors": raw,
        "valid_fraction": valid / (len(s.target.markers_T) * len(poses)),
        "rms": float(np.sqrt((errors ** 2).sum(axis=1).mean())),
        "bias": errors.mean(axis=0),
        "raw_rms": float(np.sqrt((raw ** 2).sum(axis=1).mean())),
        "max_correction": float(np.concatenate(corrections).max()),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=48)
    parser.add_argument("--supersample", type=int, default=1)
    parser.add_argument("--target", choices=tuple(TARGETS), default="discs")
    args = parser.parse_args(argv)
    renderer = TargetRenderer(target=args.target)
    s = Scenario()
    print(f"{args.poses} poses, 640x480, supersample {args.supersample}; errors in px against "
          "the ideal projection of the marker centres")
    print(f"{'camera':<16}{'valid':>7}{'RMS':>8}{'bias u':>9}{'bias v':>9}"
          f"{'RMS before correction':>23}{'largest correction':>20}")
    for label, phi in (("skewed 1.53", s.A.phi), ("skew-free", np.pi / 2)):
        A = intrinsic_matrix(s.A.l1, s.A.l2, s.A.u0, s.A.v0, phi)
        m = measure(accuracy_poses(args.poses, A=A, target=args.target), A, renderer,
                    args.supersample)
        print(f"{label:<16}{m['valid_fraction']:>7.0%}{m['rms']:>8.3f}{m['bias'][0]:>+9.3f}"
              f"{m['bias'][1]:>+9.3f}{m['raw_rms']:>23.3f}{m['max_correction']:>20.3f}")


if __name__ == "__main__":
    main()
