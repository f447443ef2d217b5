# Two consecutive boxes on the right (paper, section 4.2.2, Figure 13).
# Corridor 20 m x 3 m, walls at y = ±1.5. Both boxes span y in [-1.0, -0.2], at x in [6.6, 7.4]
# and [10.6, 11.4]: 3.2 m apart, so the forklift may come back towards the centre between them
# (and turn more than in the chicane). Free gap to the left wall: 1.7 m each (>= 1.2 m for the
# 0.80 m-wide forklift).
name: double_right
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
obstacles:
  - box: [7.0, -0.6, 0.8, 0.8]
  - box: [11.0, -0.6, 0.8, 0.8]
time_limit_s: 60
