# The default graph driving a route on the factory's road map: the `mission` node is the
# `route` operator (maps/factory.geojson, j_hall → h_press1: the main aisle, then a right turn into
# a press spur), which sends the route one leg at a time, the next when the FSM reports the last
# arrived. The simulated world is the same route (sim/scenarios/routes/hall_to_press.yml).
#
#   forkflow sim --dataflow dataflows/route.yml sim/scenarios/routes/hall_to_press.yml
#
#   bridge ──scan──▶ lidar ──points──▶ costmap ──grid──▶ fsm ──state──▶ planner ──path──▶ clmpc
#     ▲  └──pose──────────────────────────┴──────────────────┴──────────────┴───────────────┘ │
#     └────────────────────────── cmd (one tick later) ──────────────────────────────────────┘
#
# `forkflow check` validates it, `forkflow graph` draws it (Mermaid).
robot: forklift-1

machines:
  - name: robot
    zenoh: { listen: [tls/127.0.0.1:7459] }   # loopback only, mutual TLS (certificates: the development CA; `certs:` names a site CA); multicast scouting is always off

nodes:
  # The world: the simulated forklift (the CAN bridge takes its place on a real truck).
  - id: bridge
    operator: sim_bridge
    params: { scenario: ../sim/scenarios/routes/hall_to_press.yml }
    inputs:
      cmd: { from: safety/cmd, delay: 1 }   # the command of tick k drives the world at tick k+1
      safety: { from: safety/status, delay: 1 }   # its interventions, for the report
      state: { from: fsm/state, delay: 1 } # for the ground-truth metrics (time in Avoid)
      path: { from: planner/path, delay: 1 }   # for the picture
      forks: { from: mission/forks, delay: 1 } # lift / lower, for a mission with a bin

  # The route, one leg (corridor and goal) at a time.
  - id: mission
    operator: route
    params: { map: ../maps/factory.geojson, from: j_hall, to: h_press1 }
    inputs:
      pose: bridge/pose
      state: { from: fsm/state, delay: 1 }   # the next leg once the FSM reports this one arrived
      forks: bridge/forks                    # whether the forks lifted, and took the bin

  # Section 2.1: lidar beams → obstacle points in the map frame.
  - id: lidar
    operator: lidar
    inputs:
      scan: bridge/scan
      pose: bridge/pose
      mission: mission/mission   # loaded or not: which body box to filter out

  # Section 2.1: obstacle, corridor and inflation layers (eq. 1).
  - id: costmap
    operator: costmap
    inputs:
      points: lidar/points
      pose: bridge/pose
      mission: mission/mission

  # Section 4.2.3: Rotate / Move / Avoid / Stop, and Forks while the mission works the forks.
  - id: fsm
    operator: fsm
    inputs:
      pose: bridge/pose
      mission: mission/mission
      grid: costmap/grid
      path: { from: planner/path, delay: 1 }
      cmd: { from: clmpc/cmd, delay: 1 }
      forks: mission/forks   # while the forks work, the Forks state holds the truck still

  # Section 2.3: A* on the costmap (eq. 2), in the Avoid state.
  - id: planner
    operator: planner
    # A 2 m box blur keeps the A* path's bends within what the tracker can follow: with the
    # planner's default 1 m, the S-bend after the dynamic block asks for more than 2 rad/m.
    params: { smoothing_window_m: 2.0 }
    inputs:
      grid: costmap/grid
      pose: bridge/pose
      mission: mission/mission
      state: fsm/state

  # Section 3: the constrained linear MPC (eq. 3–5), solved on its banded KKT system (Clarabel behind).
  - id: clmpc
    operator: clmpc
    inputs:
      pose: bridge/pose
      mission: mission/mission
      state: fsm/state
      path: planner/path
      grid: costmap/grid

  # The safety layer, which trusts none of the stages above: the raw scan and the odometry against
  # the tracker's command (protective and warning fields, the truck's limits, a latched stop).
  # The bridge drives what it passes on.
  - id: safety
    operator: safety
    inputs:
      odom: bridge/odom
      scan: bridge/scan
      forks: bridge/forks
      estop: bridge/estop   # the drive's emergency-stop circuit: a stop holds until reset
      tracker: clmpc/cmd
