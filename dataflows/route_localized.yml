# dataflows/route.yml with the pose from localization instead of from the simulator: the route
# on the factory's road map (maps/factory.geojson), every stage placed by the `localization` node
# on the factory's site map (maps/factory.yaml, its walls), from the simulated scans and the
# drifting wheel odometry; the simulator's pose is the ground truth that judges the run.
#
#   forkflow sim --dataflow dataflows/route_localized.yml sim/scenarios/routes/hall_to_press.yml
#   forkflow run dataflows/route_localized.yml
#
#   bridge ──scan, odom──▶ localization ──pose──▶ route, lidar, costmap, fsm, planner, clmpc
#                               └──status──▶ fsm (lost: Stop, and why)
#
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
      estimate: { from: localization/pose, delay: 1 }   # judged against the truth, for the report

  # The map pose from the scans and the wheel odometry against the site map (the factory's walls:
  # `forkflow sim sim/scenarios/routes/hall_to_press.yml --export-map maps/factory.yaml`); the
  # route's first leg starts where it is first placed.
  - id: localization
    operator: localization
    params: { map: ../maps/factory.yaml }
    inputs:
      scan: bridge/scan
      odom: bridge/odom
      mission: mission/mission

  # The route, one leg (corridor and goal) at a time.
  - id: mission
    operator: route
    params: { map: ../maps/factory.geojson, from: j_hall, to: h_press1 }
    inputs:
      pose: { from: localization/pose, delay: 1 }
      state: { from: fsm/state, delay: 1 }   # the next leg once the FSM reports this one arrived
      forks: bridge/forks                    # whether the forks lifted, and took the bin

  # Section 2.1: lidar beams → obstacle points in the map frame.
  - id: lidar
    operator: lidar
    inputs:
      scan: bridge/scan
      pose: localization/pose
      mission: mission/mission   # loaded or not: which body box to filter out

  # Section 2.1: obstacle, corridor and inflation layers (eq. 1).
  - id: costmap
    operator: costmap
    inputs:
      points: lidar/points
      pose: localization/pose
      mission: mission/mission

  # Section 4.2.3: Rotate / Move / Avoid / Stop, and Forks while the mission works the forks.
  - id: fsm
    operator: fsm
    inputs:
      pose: localization/pose
      mission: mission/mission
      grid: costmap/grid
      path: { from: planner/path, delay: 1 }
      cmd: { from: clmpc/cmd, delay: 1 }
      localization: localization/status   # lost: Stop, and why
      forks: mission/forks   # while the forks work, the Forks state holds the truck still

  # Section 2.3: A* on the costmap (eq. 2), in the Avoid state.
  - id: planner
    operator: planner
    # A 2 m box blur keeps the A* path's bends within what the tracker can follow: with the
    # planner's default 1 m, the S-bend after the dynamic block asks for more than 2 rad/m.
    params: { smoothing_window_m: 2.0 }
    inputs:
      grid: costmap/grid
      pose: localization/pose
      mission: mission/mission
      state: fsm/state

  # Section 3: the constrained linear MPC (eq. 3–5), solved on its banded KKT system (Clarabel behind).
  - id: clmpc
    operator: clmpc
    inputs:
      pose: localization/pose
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
