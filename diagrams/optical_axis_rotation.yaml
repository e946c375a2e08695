# A case where IBVS fails and TBZ does not: teach by showing with the teach pose turned 152 deg
# about the camera's optical axis (joint 7 from 1.654 to -1.0 rad), everything else as the
# default scenario (the same calibration errors).
#   tbz-drake run diagrams/optical_axis_rotation.yaml                     -> converges exactly
#   tbz-drake run diagrams/optical_axis_rotation.yaml --scenario_text "{controller: !Ibvs {}}"
#                                         -> the markers leave the view within 0.2 s
# (PBVS from the same homography fails the same way.) docs/optical_axis_rotation/ has the plots.
teacher: !Showing {q_teach: [0.223, 0.323, -0.351, -0.949, 0.071, 1.926, -1.0]}
duration: 20.0
