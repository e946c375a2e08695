# Teach by zooming with the arm and both cameras behind LCM, as a real iiwa and its cameras
# would be (docs/hardware.md). Two processes, the station first:
#   tbz-drake station diagrams/teach_by_zooming_lcm.yaml
#   tbz-drake run diagrams/teach_by_zooming_lcm.yaml
# The bus is UDP multicast with ttl=0: keep it on this machine (the tests run both inside a
# network namespace of their own).
camera: !LcmImages {}
arm: !LcmIiwa {}
