# The emergency stop, pressed as the forklift cruises toward the box of right_obstacle: a test of
# the latch (no restart on its own, ISO 3691-4). Pressed at 4 s; the reset button pressed at 6 s
# while the stop is still engaged (it must do nothing); released at 8 s; the truck must stand
# until the reset button is pressed again at 14 s, then drive on to the goal.
# Corridor 20 m x 3 m, walls at y = ±1.5, the box as in right_obstacle.
name: emergency_stop
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
obstacles:
  - box: [8.0, -0.6, 0.8, 0.8]
emergency_stop: { at_s: 4.0, release_s: 8.0, reset_s: [6.0, 14.0] }
time_limit_s: 60
