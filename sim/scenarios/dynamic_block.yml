# A static box on the left, and a moving box that closes the remaining gap for a while
# (paper, section 4.2.3, Figure 15): the forklift must stop, wait, then carry on avoiding.
# Corridor 20 m x 3 m, walls at y = ±1.5. The static box spans y in [0.2, 1.0] at
# x in [8.6, 9.4], leaving a 1.7 m gap on the right (>= 1.2 m for the 0.80 m-wide forklift).
# The moving box (0.8 m x 0.8 m, y in [-1.0, -0.2]) comes down the right lane from x = 17 at
# 2 m/s, sits in that gap from 4 s to 14 s (the gaps left beside it, 0.5 m and 0.4 m, are too
# narrow to pass), then drives off at 2.3 m/s and out past the corridor's far end by 20 s.
# At 1 m/s the forklift is still about 5 m short of it when it parks.
name: dynamic_block
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
obstacles:
  - box: [9.0, 0.6, 0.8, 0.8]
  - box: [17.0, -0.6, 0.8, 0.8]
    moves: [[0, 17.0, -0.6], [4, 9.0, -0.6], [14, 9.0, -0.6], [20, 23.0, -0.6]]
time_limit_s: 60
