# 16 features on a 4x4 grid over the plate (ideal cameras): the paper's loop on many points.
# Features hidden by occlusion are dropped and the loop goes on with the visible ones
# (docs/reliability.md); run with camera: !Ideal {faults: [...]} to see it.
teacher: !Zooming {}
target: !Grid {}
