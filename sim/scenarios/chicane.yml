# A chicane: two boxes on opposite sides (paper, section 4.2.2, Figure 12).
# Corridor 20 m x 3 m, walls at y = ±1.5. First box on the right, y in [-1.0, -0.2] at
# x in [6.6, 7.4]; second on the left, y in [0.2, 1.0] at x in [11.6, 12.4]. Each leaves a
# 1.7 m free gap to the opposite wall (>= 1.2 m for the 0.80 m-wide forklift), and 4.2 m
# between them to swing across.
name: chicane
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
obstacles:
  - box: [7.0, -0.6, 0.8, 0.8]
  - box: [12.0, 0.6, 0.8, 0.8]
time_limit_s: 60
