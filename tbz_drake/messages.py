"""The LCM messages of Drake's iiwa driver and of its cameras, to and from numpy.

Pure Python on the message classes that ship with Drake (``from drake import lcmt_...``):
``lcmt_iiwa_status`` (the driver's measured joints), ``lcmt_iiwa_command`` (joint positions, the
driver's position mode) and ``lcmt_image_array`` (camera images, one RGBA image per message,
zlib-compressed). Times are ``utime``, integer microseconds.
"""

import zlib

import numpy as np
from drake import lcmt_header, lcmt_iiwa_command, lcmt_iiwa_status, lcmt_image, lcmt_image_array

#: zlib's fastest level: a 640x480 rendered frame compresses from 1.2 MB to about 18 KB in about
#: 4 ms (docs/hardware.md).
ZLIB_LEVEL = 1


def utime(t):
    """Seconds to LCM's integer microseconds."""
    return round(float(t) * 1e6)


def status_message(t, q, v, q_commanded, torque=None):
    """An ``lcmt_iiwa_status`` at time ``t`` [s]: measured positions ``q``, estimated
    velocities ``v``, the commanded positions, and the commanded torques (zero by default;
    the station has no torque sensing to report, so measured and external torques are zero)."""
    q = np.asarray(q, dtype=float)
    n = len(q)
    zero = [0.0] * n
    message = lcmt_iiwa_status()
    message.utime = utime(t)
    message.num_joints = n
    message.joint_position_measured = q.tolist()
    message.joint_velocity_estimated = np.asarray(v, dtype=float).tolist()
    message.joint_position_commanded = np.asarray(q_commanded, dtype=float).tolist()
    message.joint_position_ipo = np.asarray(q_commanded, dtype=float).tolist()
    message.joint_torque_measured = zero
    message.joint_torque_commanded = (zero if torque is None
                                      else np.asarray(torque, dtype=float).tolist())
    message.joint_torque_external = zero
    return message


def command_message(t, q):
    """An ``lcmt_iiwa_command`` at time ``t`` [s] that commands the joint positions ``q`` and
    no torques (the driver's position mode)."""
    message = lcmt_iiwa_command()
    message.utime = utime(t)
    message.num_joints = len(q)
    message.joint_position = np.asarray(q, dtype=float).tolist()
    message.num_torques = 0
    message.joint_torque = []
    return message


def compress_image(rgba):
    """``(width, height, data)`` of a ``(H, W, 4)`` uint8 RGBA image, its bytes zlib-compressed:
    the costly part of :func:`image_message`, which a publisher does once per new image."""
    rgba = np.ascontiguousarray(rgba, dtype=np.uint8)
    if rgba.ndim != 3 or rgba.shape[2] != 4:
        raise ValueError(f"rgba: must be an (H, W, 4) image, got shape {rgba.shape}")
    return rgba.shape[1], rgba.shape[0], zlib.compress(rgba.tobytes(), ZLIB_LEVEL)


def image_message(t, compressed, frame_name):
    """An ``lcmt_image_array`` at time ``t`` [s] holding one RGBA uint8 image, zlib-compressed
    (``lcmt_image.COMPRESSION_METHOD_ZLIB``) as Drake's ``ImageToLcmImageArrayT`` writes it;
    ``compressed`` is :func:`compress_image`'s ``(width, height, data)``."""
    width, height, data = compressed
    header = lcmt_header()
    header.utime = utime(t)
    header.frame_name = frame_name
    image = lcmt_image()
    image.header = header
    image.width, image.height, image.row_stride = width, height, 4 * width
    image.bigendian = False
    image.pixel_format = lcmt_image.PIXEL_FORMAT_RGBA
    image.channel_type = lcmt_image.CHANNEL_TYPE_UINT8
    image.compression_method = lcmt_image.COMPRESSION_METHOD_ZLIB
    image.data = data
    image.size = len(image.data)
    message = lcmt_image_array()
    message.header = header
    message.num_images = 1
    message.images = [image]
    return message


class BadMessage(ValueError):
    """A message that cannot be what its channel should carry."""


def image_from_message(message):
    """The ``(H, W, 4)`` uint8 RGBA image of an ``lcmt_image_array``'s first RGBA image
    (uncompressed or zlib). Raises :class:`BadMessage` naming what is wrong."""
    for image in message.images[:message.num_images]:
        if image.pixel_format != lcmt_image.PIXEL_FORMAT_RGBA:
            continue
        if image.channel_type != lcmt_image.CHANNEL_TYPE_UINT8:
            raise BadMessage("the RGBA image's channels are not uint8")
        data = image.data
        if image.compression_method == lcmt_image.COMPRESSION_METHOD_ZLIB:
            try:
                data = zlib.decompress(bytes(data))
            except zlib.error as error:
                raise BadMessage(f"the image does not decompress ({error})") from None
        elif image.compression_method != lcmt_image.COMPRESSION_METHOD_NOT_COMPRESSED:
            raise BadMessage(f"compression method {image.compression_method} is not supported "
                             "(zlib or none)")
        if image.row_stride != 4 * image.width or len(data) != image.row_stride * image.height:
            raise BadMessage(f"{len(data)} bytes do not make a {image.width}x{image.height} "
                             "RGBA image")
        return np.frombuffer(bytes(data), dtype=np.uint8).reshape(image.height, image.width, 4)
    raise BadMessage("no RGBA image in the message")


def rgba_shape(message):
    """``(height, width)`` of an ``lcmt_image_array``'s first RGBA uint8 image in a supported
    compression, or None; from the header alone, without decompressing."""
    for image in message.images[:message.num_images]:
        if (image.pixel_format == lcmt_image.PIXEL_FORMAT_RGBA
                and image.channel_type == lcmt_image.CHANNEL_TYPE_UINT8
                and image.row_stride == 4 * image.width
                and image.compression_method in (lcmt_image.COMPRESSION_METHOD_ZLIB,
                                                 lcmt_image.COMPRESSION_METHOD_NOT_COMPRESSED)):
            return image.height, image.width
    return None


def status_positions(message, num_joints):
    """``(q, v)`` of an ``lcmt_iiwa_status``, or None when it does not hold ``num_joints``
    joints (as the empty message before the first arrives)."""
    if message.num_joints != num_joints:
        return None
    return (np.asarray(message.joint_position_measured, dtype=float),
            np.asarray(message.joint_velocity_estimated, dtype=float))


def command_positions(message, num_joints):
    """The commanded positions of an ``lcmt_iiwa_command``, or None when it does not command
    ``num_joints`` joint positions."""
    if message.num_joints != num_joints or len(message.joint_position) != num_joints:
        return None
    q = np.asarray(message.joint_position, dtype=float)
    return q if np.all(np.isfinite(q)) else None


def frame_index(message_utime, rate_hz):
    """A camera frame's index from its ``utime`` at ``rate_hz`` frames a second."""
    return round(message_utime * 1e-6 * rate_hz)


def dropped(index, fraction, seed):
    """Whether frame ``index`` is one the station drops: a hash of ``(seed, index)`` against
    ``fraction``, so the same frames drop in every run and nothing is held between frames."""
    if fraction <= 0.0:
        return False
    word = zlib.crc32(f"{seed}:{index}".encode())
    return word / 2.0 ** 32 < fraction
