# 16 features on a 4x4 grid over the plate (ideal cameras): the paper's loop on many points.
# Features hidden by occlusion are dropped and the loop goes on with the visible ones
# (docs/reliability.md); run with feature_faults to see it.
mode: tbz
markers_T:
  - [-0.060, -0.060, 0.0]
  - [-0.020, -0.060, 0.0]
  - [0.020, -0.060, 0.0]
  - [0.060, -0.060, 0.0]
  - [-0.060, -0.020, 0.0]
  - [-0.020, -0.020, 0.0]
  - [0.020, -0.020, 0.0]
  - [0.060, -0.020, 0.0]
  - [-0.060, 0.020, 0.0]
  - [-0.020, 0.020, 0.0]
  - [0.020, 0.020, 0.0]
  - [0.060, 0.020, 0.0]
  - [-0.060, 0.060, 0.0]
  - [-0.020, 0.060, 0.0]
  - [0.020, 0.060, 0.0]
  - [0.060, 0.060, 0.0]
