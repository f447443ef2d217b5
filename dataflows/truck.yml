# The forklift on the real truck: nothing simulated. The drive over SocketCAN, the SICK scanner
# over Ethernet, the pose from `localization` on the site map, the mission from the road map,
# and the stack between them behind the safety layer.
#
#   can_bridge ──odom──▶ localization ◀──scan── sick_scanner (stamped on the drive's clock)
#       ▲  │                  └──pose──▶ route, lidar, costmap, fsm, planner, clmpc
#       │  └──odom, forks, e-stop──────────────────────────────────────▶ safety ◀── scan
#       └────────────────────────── cmd (one tick later) ───────────────────┘
#
# Rehearse it first: dataflows/rehearsal.yml is this path on any computer (the scanner emulated
# over loopback TCP, the virtual CAN bus with a simulated drive), dataflows/route_localized.yml
# the route on the localized pose. `forkflow check dataflows/truck.yml` validates this file
# without opening the bus or the scanner.
#
# Before the first run on a truck (each value below is a placeholder of this file, not a fact of
# your truck):
#   - build with SocketCAN: `cargo build --release --features can-bridge/socketcan`, and bring the
#     interface up: `ip link set can0 up type can bitrate 500000`;
#   - `wheel_radius_m`, `track_m`, `ticks_per_rev` measured on the truck; `dbc:` if its drive
#     controller speaks another DBC (the message and signal names must stay:
#     bridges/can/forklift.dbc);
#   - the scanner's `address` (SICK's factory default is 192.168.0.1, CoLa-B on 2112) and its
#     `mount` measured from the control point (the wheelbase centre), `upside_down` if so;
#     `login_level`/`password_hash` if the scanner is configured to demand them;
#   - the site map: `maps/factory.yaml` is the simulated factory's; a real site's is a Nav2 map
#     (a SLAM tool's map_server export: YAML + PGM) of its walls and fixed racks;
#   - the route: the site's road map (`map`, GeoJSON) and the `from`/`to` nodes; the truck must
#     stand at `from` when the run starts (its start is the localization's first pose);
#   - the robot's certificates: `certs:`/`identity:` of a site CA (`forkflow certs init`), and the
#     offboard machines, if any, as in dataflows/split.yml;
#   - run at `--speed 1` (the default): on SocketCAN the bridge's clock is its tick count ×
#     period_ms, and every stamp of the graph is on it.
#
# Processes: the stack from localization to the tracker shares one process (`process: stack`,
# one thread: a tick through it wakes it once, not once per stage); the drive's bridge, the
# scanner's driver and the safety layer keep one each, so a failed stack process leaves the
# bridge to command zero and say why, and the safety layer to watch the drive
# (docs/processes.md#several-nodes-in-one-process). Drop the `process:` lines for one process
# per node.
robot: forklift-1

machines:
  - name: robot
    zenoh: { listen: [tls/127.0.0.1:7457] }   # loopback only, mutual TLS (certificates: the development CA; `certs:` names a site CA); multicast scouting is always off

nodes:
  # The drive over CAN: commands out, wheel odometry, forks and the e-stop circuit in.
  - id: bridge
    operator: can_bridge
    params:
      bus: socketcan
      interface: can0
      wheel_radius_m: 0.10      # measure on the truck
      track_m: 0.60             # measure on the truck
      ticks_per_rev: 4096       # the encoder's
      watchdog_ms: 200
    inputs:
      cmd: { from: safety/cmd, delay: 1 }   # the command of tick k is sent at tick k+1
      safety: { from: safety/status, delay: 1 }
      state: { from: fsm/state, delay: 1 }
      path: { from: planner/path, delay: 1 }
      forks: { from: mission/forks, delay: 1 } # lift / lower, for a mission with a bin

  # The SICK scanner: its scans, stamped on the drive's clock; none once stale (the stack stops).
  - id: scanner
    operator: sick_scanner
    params:
      address: "192.168.0.1:2112"   # the scanner's IP and port (CoLa-B)
      framing: binary
      timeout_ms: 300
      mount: { x_m: 0.40, y_m: 0.0, theta_rad: 0.0 }   # measure on the truck
      range_min_m: 0.05
      range_max_m: 20.0
    inputs:
      clock: bridge/odom

  # The map pose: the scans matched against the site map, fused with the wheel odometry; lost →
  # no pose, and the FSM stops the truck saying why.
  - id: localization
    operator: localization
    process: stack
    params: { map: ../maps/factory.yaml }
    inputs:
      scan: scanner/scan
      odom: bridge/odom
      mission: mission/mission   # the route's start is the first pose

  # The mission: the route on the road map, a leg at a time.
  - id: mission
    operator: route
    process: stack
    params: { map: ../maps/factory.geojson, from: j_hall, to: h_press1 }
    inputs:
      pose: { from: localization/pose, delay: 1 }
      state: { from: fsm/state, delay: 1 }   # the next leg once the FSM reports this one arrived
      forks: bridge/forks                    # whether the forks lifted, and took the bin

  - id: lidar
    operator: lidar
    process: stack
    inputs:
      scan: scanner/scan
      pose: localization/pose
      mission: mission/mission

  - id: costmap
    operator: costmap
    process: stack
    inputs:
      points: lidar/points
      pose: localization/pose
      mission: mission/mission

  - id: fsm
    operator: fsm
    process: stack
    inputs:
      pose: localization/pose
      mission: mission/mission
      grid: costmap/grid
      path: { from: planner/path, delay: 1 }
      cmd: { from: clmpc/cmd, delay: 1 }
      localization: localization/status   # lost: Stop, and why
      forks: mission/forks

  - id: planner
    operator: planner
    process: stack
    params: { smoothing_window_m: 2.0 }
    inputs:
      grid: costmap/grid
      pose: localization/pose
      mission: mission/mission
      state: fsm/state

  - id: clmpc
    operator: clmpc
    process: stack
    inputs:
      pose: localization/pose
      mission: mission/mission
      state: fsm/state
      path: planner/path
      grid: costmap/grid

  # The safety layer trusts none of the stages above: the scanner's own scan and the wheel
  # odometry against the tracker's command.
  - id: safety
    operator: safety
    inputs:
      odom: bridge/odom
      scan: scanner/scan
      forks: bridge/forks
      estop: bridge/estop
      tracker: clmpc/cmd
