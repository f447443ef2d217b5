# The forklift on its CAN drive: the default graph (../dataflow.yml) with the `can_bridge` in
# place of the `sim_bridge` (same node id `bridge`, same links).
#
#   bridge ──scan──▶ lidar ──points──▶ costmap ──grid──▶ fsm ──state──▶ planner ──path──▶ clmpc
#     ▲  └──pose──────────────────────────┴──────────────────┴──────────────┴───────────────┘ │
#     └────────────────────────── cmd (one tick later) ──────────────────────────────────────┘
#
# As shipped it is a rehearsal: `bus: virtual` makes an in-process CAN bus with a simulated drive
# controller on it (it checks every frame's counter and CRC, stops the wheels by itself 100 ms
# after the last valid command, answers with wheel feedback at 100 Hz and its status at 10 Hz),
# and that drive moves the world of `scenario`. Every command and every wheel measurement crosses
# the CAN path through `bridges/can/forklift.dbc`; the world's lidar and localization stand in for
# the truck's. `forkflow check dataflows/hardware.yml` validates it.
#
# dataflows/truck.yml is the graph for a real truck, with all of the below. What it needs instead:
#   - `bus: socketcan` and the truck's interface (`interface: can0`, brought up beforehand with
#     `ip link set can0 up type can bitrate 500000`), in a build with `--features
#     can-bridge/socketcan`; drop `scenario` (the truck drives in the real world);
#   - `wheel_radius_m`, `track_m`, `ticks_per_rev` measured on the truck, and `dbc:` if its
#     drive controller speaks another DBC (the message and signal names must stay);
#   - the `sick_scanner` node of dataflows/rehearsal.yml for `lidar`'s and `safety`'s `scan`, and
#     the `localization` node of dataflows/localized.yml for the map-frame pose: on SocketCAN
#     the bridge publishes no scan, and its wheel odometry stands in for the pose;
#   - `forkflow run` (at `--speed 1`) paces the ticks in real time: on SocketCAN the bridge's
#     clock is its tick count × period_ms.
#   - the mission from the road map instead of a scenario file: the `route` operator of
#     dataflows/route.yml in place of `mission`.
robot: forklift-1

machines:
  - name: robot
    zenoh: { listen: [tls/127.0.0.1:7457] }   # loopback only, mutual TLS (certificates: the development CA; `certs:` names a site CA); multicast scouting is always off

nodes:
  # The drive over CAN (rehearsal: the virtual bus and a simulated drive on the scenario's world).
  - id: bridge
    operator: can_bridge
    params:
      bus: virtual                              # socketcan on the truck
      interface: can0                           # the SocketCAN interface (used with bus: socketcan)
      scenario: ../sim/scenarios/right_obstacle.yml   # the rehearsal's world (virtual bus only)
      wheel_radius_m: 0.10
      track_m: 0.60
      ticks_per_rev: 4096
      watchdog_ms: 200
    inputs:
      cmd: { from: safety/cmd, delay: 1 }   # the command of tick k is sent at tick k+1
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
    # A 2 m box blur keeps the A* path's bends within what the tracker can follow.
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
