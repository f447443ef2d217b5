# The whole hardware path on any computer: the graph of a real truck (dataflows/hardware.yml's
# nodes) with the truck's devices emulated on this machine —
#
#   bridge (can_bridge, virtual CAN bus + simulated drive on the scenario's world)
#     │ the world's ray-cast scan
#     ▼
#   emulator (sick_emulator: a SICK scanner on tcp 127.0.0.1:2112, CoLa-B telegrams)
#     ┆ TCP, loopback
#     ▼
#   scanner (sick_scanner: the driver a truck runs) ──scan──▶ localization, lidar, safety
#   localization (the scans on the site map, fused with the drive's odometry) ──pose──▶ the stack
#
# Every command and wheel measurement crosses the CAN path (bridges/can/forklift.dbc) and every
# scan the SICK path (login, `sEN LMDscandata 1`, the LMDscandata telegrams, the checks of
# frame, length and checksum). The scanner stamps its scans on the drive's clock (its `clock`
# input, the bridge's odometry), as it would on the truck, and the pose is the localization
# node's (the world's own pose is only the judge: the bridge's `estimate` input).
#
# Its processes are the truck's (dataflows/truck.yml): the stack from localization to the tracker
# in one (`process: stack`), the bridge, the scanner's driver, the emulator and the safety layer
# one each.
#
# Run it at the wall clock's pace, as the hardware would run: `forkflow run dataflows/rehearsal.yml`.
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
      estimate: { from: localization/pose, delay: 1 }   # judged against the truth, for the report

  # The truck's scanner, emulated: the world's scan served as a SICK scanner on loopback TCP.
  - id: emulator
    operator: sick_emulator
    params: { listen: "127.0.0.1:2112", scan_frequency_hz: 20 }
    inputs:
      scan: bridge/scan

  # The scanner's driver, as on the truck: CoLa-B over TCP, scans stamped on the drive's clock;
  # no scan for timeout_ms and it publishes none (the safety layer then stops on a stale scan).
  - id: scanner
    operator: sick_scanner
    params:
      address: "127.0.0.1:2112"
      framing: binary
      timeout_ms: 300
      mount: { x_m: 0.40, y_m: 0.0, theta_rad: 0.0 }   # the simulated lidar's; the truck's measured mount
      range_min_m: 0.05
      range_max_m: 20.0
    inputs:
      clock: bridge/odom

  # The map pose, as on the truck: the scanner's scans matched on the site map, fused with the
  # drive's wheel odometry; told where the truck was set down (the scenario's start). Lost, and
  # it sends no pose and the FSM stops, saying so.
  - id: localization
    operator: localization
    process: stack
    params:
      map: ../maps/right_obstacle.yaml   # forkflow sim sim/scenarios/right_obstacle.yml --export-map …
      filter: { initial_pose: [0.5, 0.0, 0.0] }
    inputs:
      scan: scanner/scan
      odom: bridge/odom
      mission: mission/mission

  # The corridor and goal to drive to, from a scenario file (dataflows/route.yml takes them from
  # the road map instead: the `route` operator).
  - id: mission
    operator: mission_source
    process: stack
    params: { scenario: ../sim/scenarios/right_obstacle.yml }
    inputs:
      pose: bridge/odom   # only for the stamps: the mission goes out before there is a map pose

  # Section 2.1: lidar beams → obstacle points in the map frame.
  - id: lidar
    operator: lidar
    process: stack
    inputs:
      scan: scanner/scan
      pose: localization/pose
      mission: mission/mission   # loaded or not: which body box to filter out

  # Section 2.1: obstacle, corridor and inflation layers (eq. 1).
  - id: costmap
    operator: costmap
    process: stack
    inputs:
      points: lidar/points
      pose: localization/pose
      mission: mission/mission

  # Section 4.2.3: Rotate / Move / Avoid / Stop.
  - id: fsm
    operator: fsm
    process: stack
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
    process: stack
    # A 2 m box blur keeps the A* path's bends within what the tracker can follow.
    params: { smoothing_window_m: 2.0 }
    inputs:
      grid: costmap/grid
      pose: localization/pose
      mission: mission/mission
      state: fsm/state

  # Section 3: the constrained linear MPC (eq. 3–5), solved on its banded KKT system (Clarabel behind).
  - id: clmpc
    operator: clmpc
    process: stack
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
      scan: scanner/scan
      forks: bridge/forks
      estop: bridge/estop   # the drive's emergency-stop circuit: a stop holds until reset
      tracker: clmpc/cmd
