"""The Scenario: everything a run needs, loadable from YAML.

Every quantity has a default, so ``Scenario()`` is the default teach-by-zooming run. Each
choice is a field holding one of several config types, written in YAML with its type's tag:

.. code-block:: yaml

    teacher: !Showing {q_teach: [0.135, 0.419, -0.294, -1.157, 0.173, 1.593, 1.347]}
    camera: !Ideal {noise_px: 0.5, seed: 3}
    controller: !Tbz {refine: !NoRefine {}}
    arm: !Simulated {q0: [0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.654]}
    target: !Discs {}

:func:`load_scenario` reads a file and an inline override through one deep merge
(:func:`tbz_drake.schema.merge`), which every command and the Python API share. Angles in YAML
are degrees; lengths metres; pixels pixels.
"""

from dataclasses import dataclass, field
from pathlib import Path

from tbz_drake import schema
from tbz_drake.arms import ARM_TYPES, ArmChoice
from tbz_drake.arms.simulated import Simulated
from tbz_drake.cameras import CAMERA_TYPES, CameraChoice
from tbz_drake.cameras.ideal import Ideal
from tbz_drake.config import Intrinsics, Pose, check_positive
from tbz_drake.controllers import ControllerChoice
from tbz_drake.controllers.tbz import Tbz
from tbz_drake.legacy import refuse_old_form
from tbz_drake.recovery import BackOut, RecoveryChoice
from tbz_drake.targets import Discs, TargetChoice
from tbz_drake.teachers import TeacherChoice, Zooming


@dataclass
class Scenario:
    """A run: who teaches, what the cameras are, which controller, the arm, the target, and the
    truth and the estimates of the calibration.

    Cameras default to the paper's Section 6 intrinsics: on-board ``A`` (868/878, centre
    345/245) and the fixed camera's (the teacher's ``A_f`` 571/571, centre 302/272, zoomed to
    ``A_star`` 1596/1597), skew 1.53 rad for both. ``A_hat`` and ``X_EC_hat`` are the
    controller's best guesses; ``A`` and ``X_EC`` are the truth the simulation uses.
    """

    teacher: TeacherChoice = field(default_factory=Zooming)
    """Who takes the desired image: ``!Zooming {...}`` (teach by zooming: the zoomed fixed
    camera) or ``!Showing {q_teach: [...]}`` (teach by showing: the on-board camera itself, at
    ``q_teach``)."""
    camera: CameraChoice = field(default_factory=Ideal)
    """The camera model of both cameras: ``!Ideal {...}`` (exact projection of the features,
    fast) or ``!Rendered {...}`` (Drake's VTK renderer and a feature extractor on the
    pixels)."""
    controller: ControllerChoice = field(default_factory=Tbz)
    """``!Tbz {...}`` (eqs. 42, 60, with the precision stage by default), or a baseline on the
    same features and calibration: ``!Ibvs {...}``, ``!Pbvs {...}`` or ``!Hbvs {...}``."""
    arm: ArmChoice = field(default_factory=Simulated)
    """The arm and where it starts: ``!Simulated {...}`` (the iiwa-like arm simulated in the
    diagram, the default), ``!FreeFlying {...}`` (the camera alone, moved by the commanded
    twist), ``!FromModel {...}`` (any arm from a URDF or SDFormat file) or ``!LcmIiwa {...}`` (an
    iiwa, or the station that stands in for it, over LCM; with ``camera: !LcmImages {}``)."""
    target: TargetChoice = field(default_factory=Discs)
    """The target plate: ``!Discs {}`` (models/target.sdf, 4 coloured discs), ``!Grid {}``
    (models/target_grid.sdf, 16 discs) or ``!Points {markers_T: [...]}`` (any coplanar layout,
    ideal cameras)."""
    recovery: RecoveryChoice = field(default_factory=BackOut)
    """What the loop does when a feature leaves the image: ``!BackOut {memory_s,
    max_recoveries}`` (retrace the recent motion until every feature is seen again, then go
    on; the default) or ``!Hold {}`` (stop the arm where it is)."""
    A: Intrinsics = field(default_factory=Intrinsics)
    """The on-board camera's true intrinsics (eq. 9)."""
    A_hat: Intrinsics = field(default_factory=lambda: Intrinsics(900.0, 850.0, 335.0, 255.0, 1.55))
    """The controller's estimate of ``A`` (it never sees the truth)."""
    image_width: int = 640
    """Image width of both cameras [px]."""
    image_height: int = 480
    """Image height of both cameras [px]."""
    X_EC: Pose = field(default_factory=lambda: Pose([0.06, 0.0, 0.02], [0.0, 0.0, 0.0]))
    """The on-board camera's true pose in the end-effector frame E."""
    X_EC_hat: Pose = field(default_factory=lambda: Pose([0.06, 0.0, 0.02], [4.15, 0.0, 0.0]))
    """The controller's estimate of ``X_EC`` (its rotation is ``R_EC_hat``, eq. 63)."""
    X_WT: Pose = field(default_factory=lambda: Pose([0.6, 0.0, 0.0], [0.0, 0.0, 0.0]))
    """The target plate's pose in the world W."""
    occluder: Pose | None = None
    """Where to put an occluder (models/occluder.sdf, a dark 1 cm sphere) in the world, to test
    features hidden behind another object; none by default."""
    Z1_star_hat: float = 0.6
    """The guess of point 1's depth at the desired pose, ``Z1*`` [m] (eq. 59): the constant every
    controller uses, or with ``depth: !AdaptiveDepth`` the initial value of the online
    estimate."""
    camera_rate_hz: float = 30.0
    """Frame rate of both cameras, and the rate of the estimator and the controllers [Hz]."""
    duration: float = 20.0
    """Simulated time [s]."""
    converged_e_w: float | None = None
    """A run of the paper's laws alone has converged when ``|e_w|`` ends below this [rad];
    default the camera model's (1e-4 ideal, 1e-2 rendered)."""
    converged_e_v: float | None = None
    """Likewise for ``|e_v|``; default 1e-4 ideal, 2e-3 rendered."""
    converged_twist: float | None = None
    """A twist-settled controller (IBVS, PBVS, HBVS, TBZ with the precision stage) has converged
    when its twist, averaged over the last second, is below this [rad/s and m/s]; default the
    camera model's (1e-4 ideal noise-free, 2e-3 rendered or quantised, 0.02 per px of noise)."""

    def check(self):
        """Raise ``ValueError`` naming the first invalid field; returns the scenario."""
        for name in ("image_width", "image_height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 8:
                raise ValueError(f"{name}: must be an integer of at least 8 pixels, got {value!r}")
        for name in ("A", "A_hat"):
            getattr(self, name).check(name)
        for name in ("X_EC", "X_EC_hat", "X_WT", "occluder"):
            if getattr(self, name) is not None:
                getattr(self, name).check(name)
        for name, low, high, unit in (("camera_rate_hz", 1.0, 1000.0, " Hz"),
                                      ("duration", 0.0, 3600.0, " s")):
            value = getattr(self, name)
            check_positive(value, name)
            if not low <= value <= high:
                raise ValueError(f"{name}: must be between {low:g} and {high:g}{unit}, got "
                                 f"{value:g}")
        check_positive(self.Z1_star_hat, "Z1_star_hat")
        for name in ("converged_e_w", "converged_e_v", "converged_twist"):
            value = getattr(self, name)
            if value is not None:
                check_positive(value, name)
        # The parts, each with its own checks; the target first, which the others read.
        for name in ("target", "arm", "teacher", "camera", "controller"):
            getattr(self, name).check(self, name)
        self.recovery.check("recovery")
        self._check_link()
        return self

    def _check_link(self):
        """An arm behind a link has no plant to place a camera on, and images that come over a
        link need an arm behind one."""
        arm, camera = self.arm, self.camera
        if arm.behind_link == camera.over_link:
            return
        over = ", ".join(f"!{t.__name__}" for t in CAMERA_TYPES if t.over_link)
        behind = ", ".join(f"!{t.__name__}" for t in ARM_TYPES if t.behind_link)
        if arm.behind_link:
            raise ValueError(f"camera: an arm behind LCM has no plant in the control diagram "
                             f"to place a camera on (arm: !{type(arm).__name__}); use camera: "
                             f"{over}, got !{type(camera).__name__}")
        raise ValueError(f"camera: images over LCM go with an arm over LCM; use arm: {behind}, "
                         f"got !{type(arm).__name__}")

    def convergence_thresholds(self):
        """``(e_w, e_v)`` bounds of the paper's laws' verdict: the scenario's, or the camera
        model's."""
        e_w, e_v = self.camera.error_bounds()
        return (e_w if self.converged_e_w is None else self.converged_e_w,
                e_v if self.converged_e_v is None else self.converged_e_v)

    def settled_bound(self):
        """The twist bound [rad/s and m/s] of a twist-settled controller's verdict: the
        scenario's, or the camera model's."""
        if self.converged_twist is not None:
            return self.converged_twist
        return self.camera.settled_twist()


def merge_scenario(scenario, data, source="scenario_text", check=True):
    """``scenario`` with ``data`` (YAML text, or data as :func:`tbz_drake.schema.read_yaml`
    gives it) merged over it deeply, and checked unless ``check`` is false. The one merge path
    of every command; ``scenario`` is not changed."""
    if isinstance(data, str):
        data = schema.read_yaml(data, source)
    refuse_old_form(data, source)
    merged = schema.merge(scenario, data, source)
    return merged.check() if check else merged


def load_scenario(path=None, text=None):
    """A :class:`Scenario` from a YAML file and/or an inline YAML string (the string wins),
    merged deeply over the defaults (:func:`merge_scenario`).

    Every problem -- a YAML syntax error, an unknown key, a wrong type or tag, a value out of
    range, a key of the old flat form (with its new spelling) -- raises ``ValueError`` with one
    line naming the field (``FileNotFoundError`` for a missing file).
    """
    scenario = Scenario()
    sources = [] if path is None else [(str(path), Path(path).read_text())]
    if text is not None:
        sources.append(("scenario_text", text))
    for source, content in sources:
        scenario = merge_scenario(scenario, content, source, check=False)
    return scenario.check()


def dump_scenario(scenario, minimal=False):
    """``scenario`` as YAML that :func:`load_scenario` reads back to an equal scenario: every
    field, or with ``minimal`` only those that differ from the defaults."""
    return schema.dump(scenario, Scenario() if minimal else None)

