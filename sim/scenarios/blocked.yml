# The corridor is closed wall to wall: three pallets side by side at x in [9.6, 10.4] cover
# y in [-1.5, 1.5], so there is no free gap (by design: this is the one scenario with less than
# the 1.2 m a 0.80 m-wide forklift needs). The forklift must stop safely short of them and stay
# stopped: expected to fail to reach the goal, with no collision.
name: blocked
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
obstacles:
  - box: [10.0, -1.0, 0.8, 1.0]
  - box: [10.0, 0.0, 0.8, 1.0]
  - box: [10.0, 1.0, 0.8, 1.0]
time_limit_s: 30
expect: failure
