"""``camera: !LcmImages {...}``: both cameras' images arrive over LCM (``lcmt_image_array``),
from the station that renders them or from real cameras, into the same feature extractors as
``!Rendered`` (docs/hardware.md). Goes with ``arm: !LcmIiwa``."""

from dataclasses import dataclass, field
from typing import Union

from drake import lcmt_image_array
from pydrake.systems.lcm import LcmSubscriberSystem

from tbz_drake.cameras.base import CameraModel, CameraPorts
from tbz_drake.cameras.rendered import Detection, Klt, Rendered
from tbz_drake.config import check_channels
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.systems.lcm_link import LcmImageReader


@dataclass
class LcmImages(CameraModel):
    """The on-board camera's images on ``onboard_channel`` and the teacher's (the fixed
    camera's in teach by zooming, the on-board camera's at the teach pose in teach by showing)
    on ``teacher_channel``; features extracted as ``!Rendered`` extracts them. The station
    renders them with ``supersample`` and ``backend``."""

    extractor: Union[Detection, Klt] = field(default_factory=Detection)
    """How the features are found in the images: ``!Detection {}`` or ``!Klt {}``, as for
    ``!Rendered``."""
    supersample: int = 1
    """The station renders this many times finer (as ``!Rendered``'s)."""
    backend: str = ""
    """The station's ``RenderEngineVtkParams.backend`` (as ``!Rendered``'s)."""
    onboard_channel: str = "ONBOARD_CAMERA"
    """The on-board camera's ``lcmt_image_array`` channel."""
    teacher_channel: str = "TEACHER_CAMERA"
    """The teaching camera's ``lcmt_image_array`` channel."""

    order = 2
    renders = False  # the controller has no renderer: the images come over the link
    over_lcm = True

    def check(self, scenario, name="camera"):
        """Raise ``ValueError`` naming the first invalid field."""
        self.rendered().check(scenario, name)
        if not getattr(scenario.arm, "remote", False):
            raise ValueError(f"{name}: images over LCM go with an arm over LCM; use arm: "
                             f"!LcmIiwa {{}}, got !{type(scenario.arm).__name__}")
        check_channels(self, "onboard_channel", "teacher_channel", name)

    def rendered(self):
        """The station's camera model: ``!Rendered`` with this one's extractor and render
        settings."""
        return Rendered(extractor=self.extractor, supersample=self.supersample,
                        backend=self.backend)

    def error_bounds(self):
        return self.rendered().error_bounds()

    def settled_twist(self):
        return self.rendered().settled_twist()

    def _reader(self, builder, link, name, channel):
        s = link.scenario
        rate = s.camera_rate_hz
        subscriber = builder.AddNamedSystem(f"{name}_subscriber", LcmSubscriberSystem.Make(
            channel, lcmt_image_array, link.lcm))
        reader = builder.AddNamedSystem(f"{name}_images", LcmImageReader(
            width=s.image_width, height=s.image_height, rate_hz=rate,
            offset=phase_offset(Phase.CAMERA, rate)))
        builder.Connect(subscriber.get_output_port(), reader.get_input_port())
        features = builder.AddNamedSystem(name, self.extractor.make(s))
        builder.Connect(reader.GetOutputPort("color_image"), features.get_input_port())
        return CameraPorts(features, features.GetOutputPort("pixels"),
                           features.GetOutputPort("valid"), frames=reader.GetOutputPort("frames"),
                           frame_time=reader.GetOutputPort("frame_time"))

    def add_onboard(self, builder, link):
        """The on-board camera's images from ``onboard_channel``, with the extractor."""
        return self._reader(builder, link, "onboard_camera", self.onboard_channel)

    def add_zooming(self, builder, link, teacher):
        """The fixed camera's images from ``teacher_channel`` (the station zooms it)."""
        return self._reader(builder, link, "fixed_camera", self.teacher_channel)

    def add_at_pose(self, builder, link, q):
        """The teach image from ``teacher_channel`` (the station renders it at ``q``)."""
        return self._reader(builder, link, "teach_camera", self.teacher_channel)
