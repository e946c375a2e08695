"""``camera: !LcmImages {...}``: both cameras' images arrive over LCM (``lcmt_image_array``),
from the station that renders them or from real cameras, into the same feature extractors as
``!Rendered`` (docs/hardware.md). Goes with ``arm: !LcmIiwa``."""

from dataclasses import dataclass, field

from drake import lcmt_image_array
from pydrake.systems.lcm import LcmSubscriberSystem

from tbz_drake.cameras.base import CameraModel, CameraPorts
from tbz_drake.cameras.rendered import Detection, Klt, Rendered
from tbz_drake.cameras.station_cameras import StationCameras
from tbz_drake.config import check_channels
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.systems.lcm_link import LcmImageReader
from tbz_drake.systems.lcm_station import CameraTrigger


@dataclass
class LcmImages(CameraModel):
    """The on-board camera's images on ``onboard_channel`` and the teacher's (the fixed
    camera's in teach by zooming, the on-board camera's at the teach pose in teach by showing)
    on ``teacher_channel``; features extracted as ``!Rendered`` extracts them. The station
    renders them with ``supersample`` and ``backend``."""

    extractor: Detection | Klt = field(default_factory=Detection)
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
    over_link = True

    def check(self, scenario, name="camera"):
        """Raise ``ValueError`` naming the first invalid field."""
        self.stand_in().check(scenario, name)
        check_channels(self, "onboard_channel", "teacher_channel", name)

    def stand_in(self):
        """The station's camera model: ``!Rendered`` with this one's extractor and render
        settings."""
        return Rendered(extractor=self.extractor, supersample=self.supersample,
                        backend=self.backend)

    def error_bounds(self):
        return self.stand_in().error_bounds()

    def settled_twist(self):
        return self.stand_in().settled_twist()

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

    def add_station_cameras(self, builder, scene, lcm, drop_fraction=0.0, seed=0):
        """The far end of the images in a station (:mod:`tbz_drake.station`), on the stand-in's
        ``scene`` (whose camera model is :meth:`stand_in`'s): a
        :class:`~tbz_drake.systems.lcm_station.CameraTrigger` that hands each frame to the
        cameras' own process (:class:`~tbz_drake.cameras.station_cameras.StationCameras`),
        which renders the on-board camera and the teacher's and drops ``drop_fraction`` of the
        frames (seeded by ``seed``), and any frame it cannot render in time: the arm keeps real
        time. Returns ``{"<camera>_publisher": counts}``, each a callable of the root context
        giving ``[sent, dropped, late]``."""
        s = scene.scenario
        rate = s.camera_rate_hz
        device = StationCameras(s, channels={"onboard_camera": self.onboard_channel,
                                             "teacher_camera": self.teacher_channel},
                                drop_fraction=drop_fraction, seed=seed)
        kinematics = s.arm.kinematics()
        trigger = builder.AddNamedSystem("cameras", CameraTrigger(
            device=device, lcm=lcm, num_positions=kinematics.num_positions,
            num_velocities=kinematics.num_velocities, rate_hz=rate,
            offset=phase_offset(Phase.TRACK, rate)))
        builder.Connect(scene.state, trigger.get_input_port())
        scene.parts["cameras"] = device  # its process lives as long as the scene
        return {f"{name}_publisher": (lambda _, name=name: device.counts[name])
                for name in ("onboard_camera", "teacher_camera")}
