# Default teach by zooming: the fixed camera (paper's 571 px lens) zooms to 1596/1597 px in 1 s,
# its image is recorded, and the arm servos its on-board camera (868/878 px) to it.
# Calibration error: A_hat off by ~4% focal, 10 px centre, 0.02 rad skew; R_EC off by 4.15 deg.
teacher: !Zooming {}
duration: 20.0
