# Kept for cli/tests/random.rs: stopped at an angle beside the first box (its QP has no solution
# from there, and backing out is blocked), the forklift gets on only by turning in place first.
# Generated: `forkflow sim --random` family seed 1, case 9. Straight corridor, narrowest gap 1.405 m, a box that drives in and parks beside the way.
name: turn_before_gap
corridor: { points: [[0.000, 0.000], [23.772, 0.000]], width: 2.829 }
walls: true
start: [0.5, 0.0, 0.0]
goal: [22.772, 0.000]
speed: 0.690
lidar: { noise_std: 0.02, seed: 10 }
obstacles:
  - box: [6.530, -0.824, 0.883, 0.748]
  - box: [25.772, -0.685, 0.800, 1.387]
    moves: [[0, 25.772, -0.685], [9.328, 14.043, -0.685]]
time_limit_s: 134
