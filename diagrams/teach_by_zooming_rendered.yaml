# Teach by zooming with rendered cameras: Drake's VTK renderer draws both cameras' 640x480
# images at 30 Hz (skew applied as a pixel map), and the features are the colour discs' centres
# extracted from the pixels. Same equilibrium as the ideal run, within 2 mm / 0.2 deg
# (tests/test_rendered_runs.py); about 1.3-1.5x real time on 2 cores (docs/benchmarks.md).
teacher: !Zooming {}
camera: !Rendered {}
duration: 20.0
