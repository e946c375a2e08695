# Teach by showing with the arm and the on-board camera behind LCM (docs/hardware.md): the
# station renders the teach image at q_teach and sends it on the teacher's channel. Start
# tbz-drake station diagrams/teach_by_showing_lcm.yaml first, then run this file.
teacher: !Showing {}
camera: !LcmImages {}
arm: !LcmIiwa {}
duration: 20.0
