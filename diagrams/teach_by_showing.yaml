# Teach by showing: the desired image is the on-board camera's own, taken at q_teach.
teacher: !Showing {}
duration: 20.0
