# The 16-disc target (models/target_grid.sdf: 4 coloured anchors, 12 magenta discs on a 4x4
# grid) seen by rendered cameras, in teach by zooming. The loop uses every disc it sees.
teacher: !Zooming {}
camera: !Rendered {}
target: !Grid {}
