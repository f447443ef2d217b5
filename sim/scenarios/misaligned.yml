# The forklift starts across the corridor, heading 90° (1.5708 rad) from its direction: the FSM
# must Rotate in place first, then Move. Corridor 20 m x 3 m, no obstacle (the whole 3 m is
# free). Turning in place sweeps a circle of radius hypot(0.92, 0.40) = 1.00 m around the
# control point at (1.5, 0): it stays inside the walls at y = ±1.5 and ahead of the start line.
name: misaligned
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [1.5, 0.0, 1.5708]
goal: [19.0, 0.0]
speed: 1.0
time_limit_s: 60
