# The default graph seen from ROS 2: every stage of dataflow.yml, and the `ros2_bridge` node, a
# client of the ROS 2 system's zenoh router (rmw_zenohd, `ros2 run rmw_zenoh_cpp rmw_zenohd`, on
# its default tcp/127.0.0.1:7447). It speaks rmw_zenoh (ROS 2 Jazzy and later), so with
# RMW_IMPLEMENTATION=rmw_zenoh_cpp `ros2 topic list` shows /forklift_1/scan, /forklift_1/odom,
# /forklift_1/plan, /forklift_1/cmd_vel, /forklift_1/costmap, /forklift_1/state and /tf, and
# RViz draws them (fixed frame `map`). forkflow's own router stays on 7457, so both run side by
# side. docs/ros2.md says more; `scan_in` takes a ROS 2 lidar driver's scans instead.
#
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

  # The corridor and goal to drive to, from a scenario file (dataflows/route.yml takes them from
  # the road map instead: the `route` operator).
  - id: mission
    operator: mission_source
    params: { scenario: ../sim/scenarios/right_obstacle.yml }
    inputs:
      pose: bridge/pose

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

  # Section 4.2.3: Rotate / Move / Avoid / Stop.
  - id: fsm
    operator: fsm
    inputs:
      pose: bridge/pose
      mission: mission/mission
      grid: costmap/grid
      path: { from: planner/path, delay: 1 }
      cmd: { from: clmpc/cmd, delay: 1 }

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

  # ROS 2: the stack's topics on the ROS 2 system's router (publishing only; it drives nothing).
  - id: ros2
    operator: ros2_bridge
    params:
      connect: tcp/127.0.0.1:7447   # rmw_zenohd's default; `tls/…` with `tls: { ca, cert, key }`
      domain_id: 0                  # ROS_DOMAIN_ID
      # namespace: /forklift_1      # default: the robot id as a ROS name
      # scan_in: /scan              # a ROS 2 lidar driver's LaserScan as this node's `scan` output
    inputs:
      scan: bridge/scan
      pose: bridge/pose
      path: planner/path
      cmd: safety/cmd
      grid: costmap/grid
      state: fsm/state
