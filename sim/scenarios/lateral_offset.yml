# Gain tuning (paper, section 4.2.1, Figure 10): a straight, empty 20 m x 3 m corridor, the
# forklift starting 1 m left of the centre line, parallel to it; it must converge to the centre
# without oscillating. No obstacle: the whole 3 m is free (the footprint's left edge starts at
# y = 1.4, inside the wall at 1.5).
name: lateral_offset
corridor: { points: [[0, 0], [20, 0]], width: 3.0 }
start: [0.5, 1.0, 0.0]
goal: [19.0, 0.0]
speed: 1.0
time_limit_s: 60
