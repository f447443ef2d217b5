# One box on the right of the corridor (paper, section 4.2.2, Figure 11).
# Corridor 20 m x 3 m, walls at y = ±1.5. The box spans y in [-1.0, -0.2] at x in [7.6, 8.4]:
# it covers the right 0.2 m of the forklift's path along the centre line, so the forklift must
# swerve left; the free gap between the box and the left wall is 1.7 m (>= 1.2 m for the
# 0.80 m-wide forklift).
name: right_obstacle
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
obstacles:
  - box: [8.0, -0.6, 0.8, 0.8]
time_limit_s: 60
