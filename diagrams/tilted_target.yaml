# Teach by zooming on a target plate tilted 30 deg about the world y axis, away from facing the
# fixed camera. The paper's controller alone (refine: !NoRefine {}) ends at joint 6's limit with
# about 6 px of image error, although the pose that best reproduces the zoomed image (1.08 px
# RMS) is within the arm's reach; the default precision stage lands there (docs/design.md
# section 10).
teacher: !Zooming {}
X_WT: {xyz: [0.6, 0.0, 0.0], rpy_deg: [0.0, 30.0, 0.0]}
duration: 15.0
