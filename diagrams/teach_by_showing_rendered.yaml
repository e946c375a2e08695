# Teach by showing with rendered cameras. The teach image is rendered with the arm at q_teach.
# Supersampling 2x anti-aliases the render: with plain 640x480 renders the ~0.04 px centroid
# noise lets the pose wander ~4 mm / 0.4 deg along the tilt-translation ambiguity of 4 close
# coplanar points; at 2x it ends within 0.5 mm / 0.05 deg (4x the render cost).
teacher: !Showing {}
camera: !Rendered {supersample: 2}
duration: 10.0
