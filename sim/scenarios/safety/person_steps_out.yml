# A person steps out from the right wall into the forklift's lane, about 2 m ahead of its front,
# as it passes at 1 m/s: a test of the safety layer (dataflows/rogue.yml drives straight on,
# blind; the safety layer must stop it before the person). Corridor 20 m x 3 m, walls at
# y = ±1.5. The person (0.5 m x 0.5 m) waits at y = -1.2 beside x = 10.0 until 8.0 s, then walks
# to the centre line at 2 m/s and stands there.
name: person_steps_out
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 0.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
obstacles:
  - box: [10.0, -1.2, 0.5, 0.5]
    moves: [[0, 10.0, -1.2], [8.0, 10.0, -1.2], [8.6, 10.0, 0.0], [60, 10.0, 0.0]]
time_limit_s: 20
expect: failure
