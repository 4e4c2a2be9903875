"""Scenes shared by the footprint and robot tests."""

# the Husky preset at a 0.915 m push door (the integrator's h915 scene)
H915 = """
name = "husky-push-915"
[robot]
preset = "husky-ur10"
[door]
hinge = [0.0, -0.4575]
closed_angle_deg = 90.0
open_angle_deg = -90.0
width = 0.915
handle_distance = 0.84
handle_height = 0.95
[start]
pose = [-2.4, 0.0, 0.0]
[goal]
pose = [2.4, 0.0, 0.0]
[planner]
duration = 24.0
steps = 120
"""

RECT = [[0.4, 0.25], [-0.4, 0.25], [-0.4, -0.25], [0.4, -0.25]]  # [m] 0.8 x 0.5 m, CCW
