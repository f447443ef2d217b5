# Kept for cli/tests/random.rs: an avoidance ends near the goal with the forklift 0.35 m off the
# centre line, and the line ends beside the goal: the forklift backs out for a run-up and comes
# to the goal on the planner's path (it stood there in Move until the time limit before).
# Generated: `forkflow sim --random` family seed 1, case 846. Bend corridor, narrowest gap 1.202 m.
name: short_of_goal
corridor: { points: [[0.000, 0.000], [15.068, 0.000], [25.171, -3.396]], width: 3.346 }
walls: true
start: [0.5, 0.0, 0.0]
goal: [24.223, -3.078]
speed: 0.992
lidar: { noise_std: 0.02, seed: 847 }
obstacles:
  - box: [5.740, 0.657, 0.651, 1.599]
  - box: [8.806, 0.749, 0.891, 1.419]
  - box: [20.601, -1.238, 0.718, 2.122]
    yaw: -0.324289
time_limit_s: 108
