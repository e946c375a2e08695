# Your own arm from its model file: a 6-joint arm (models/six_joint_arm.urdf, not iiwa-like),
# teach by zooming. Its base is welded to the world at the origin, the camera on its flange at
# X_EC, its limits read from the model; it starts about 10 cm and 12 deg from the goal.
# `--scenario_text "{teacher: !Showing {}}"` teaches by showing at its q_teach.
arm: !FromModel
  file: package://tbz_drake_models/six_joint_arm.urdf
  base_frame: arm6_base
  flange_frame: arm6_flange
  q0: [-0.219, 0.384, 0.756, -1.309, -3.225, -1.678]
  q_teach: [-0.0605, 0.5067, 0.6529, -1.1529, -3.0862, -1.722]
duration: 20.0
