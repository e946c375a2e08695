"""Leaving the simulator: the arm and the cameras over LCM, as Drake's iiwa driver speaks
(docs/hardware.md).

* :mod:`~tbz_drake.hardware.messages` -- the messages (``lcmt_iiwa_status``,
  ``lcmt_iiwa_command``, ``lcmt_image_array``) to and from numpy, pure Python;
* :mod:`~tbz_drake.hardware.arm` -- ``arm: !LcmIiwa {...}``, the arm behind LCM, and the start
  check;
* :mod:`~tbz_drake.hardware.remote` -- the control diagram without a plant;
* :mod:`~tbz_drake.hardware.station` -- the station diagram that stands in for the hardware.
"""
