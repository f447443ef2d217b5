# The default graph with the pose from localization instead of from the simulator: the
# `localization` node matches the simulated scans against a site map, fused with the drifting
# wheel odometry, and every stage takes its pose; the simulator's pose is the ground truth that
# judges the run, never an input.
#
#   bridge ──scan, odom──▶ localization ──pose──▶ lidar, costmap, fsm, planner, clmpc
#                               └──status──▶ fsm (lost: Stop, and why)
#
# `forkflow sim --dataflow dataflows/localized.yml SCENARIO` localizes on the scenario's own site
# map (its walls and static boxes, drawn as `forkflow sim SCENARIO --export-map` draws it);
# `forkflow run` reads `map` below (the default scenario's, from --export-map).
robot: forklift-1

machines:
  - name: robot
    zenoh: { listen: [tls/127.0.0.1:7457] }   # loopback only, mutual TLS (certificates: the development CA; `certs:` names a site CA); multicast scouting is always off

nodes:
  # The world: the simulated forklift (the CAN bridge takes its place on a real truck).
  - id: bridge
    operator: sim_bridge
    params: { scenario: ../sim/scenarios/right_obstacle.yml }
    inputs:
      cmd: { from: safety/cmd, delay: 1 }   # the command of tick k drives the world at tick k+1
      safety: { from: safety/status, delay: 1 }   # its interventions, for the report
      state: { from: fsm/state, delay: 1 } # for the ground-truth metrics (time in Avoid)
      path: { from: planner/path, delay: 1 }   # for the picture
      estimate: { from: localization/pose, delay: 1 }   # judged against the truth, for the report

  # The map pose from the scans and the wheel odometry (a Nav2 map; the mission's start as the
  # first guess). Lost — no match to the map for lost_hold_s — and it sends no pose, and the
  # FSM stops, saying so.
  - id: localization
    operator: localization
    params: { map: ../maps/right_obstacle.yaml }
    inputs:
      scan: bridge/scan
      odom: bridge/odom
      mission: mission/mission

  # The corridor and goal to drive to, from a scenario file (dataflows/route.yml takes them from
  # the road map instead: the `route` operator).
  - id: mission
    operator: mission_source
    params: { scenario: ../sim/scenarios/right_obstacle.yml }
    inputs:
      pose: bridge/odom   # only for the stamps: the mission goes out before there is a map pose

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

  # Section 4.2.3: Rotate / Move / Avoid / Stop.
  - id: fsm
    operator: fsm
    inputs:
      pose: localization/pose
      mission: mission/mission
      grid: costmap/grid
      path: { from: planner/path, delay: 1 }
      cmd: { from: clmpc/cmd, delay: 1 }
      localization: localization/status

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
