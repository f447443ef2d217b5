# One forklift under the fleet manager: the route graph (dataflows/route.yml) with a `fleet_link`
# node that connects to `forkflow fleet` over zenoh. The `mission` node is the `route` operator
# under the manager (`home: charger`): its orders come from the link, its progress goes back.
# The simulated forklift is parked at the charger, facing the dead end; the run ends at the
# scenario's time limit (`fleet: true`), whatever the manager does.
#
#   forkflow fleet --map maps/factory.geojson --robots forklift-1 --missions 1 &
#   forkflow run dataflows/fleet_robot.yml --speed 5
#
# `forkflow check` validates it, `forkflow graph` draws it (Mermaid).
robot: forklift-1

machines:
  - name: robot
    # Mutual TLS, as every link: the development CA's `<robot>.robot` certificate unless `certs:`
    # names the site's (docs/security.md). The `fleet_link` node and a shared simulated world
    # present the same certificate to the fleet manager, whose router lets it put only this
    # forklift's progress and footprint. Loopback only; multicast scouting is always off.
    zenoh: { listen: [tls/127.0.0.1:7451] }

nodes:
  # The world: the simulated forklift (the CAN bridge takes its place on a real truck).
  - id: bridge
    operator: sim_bridge
    params: { scenario: ../sim/scenarios/fleet/parked_at_charger.yml, fleet: true }
    inputs:
      cmd: { from: safety/cmd, delay: 1 }   # the command of tick k drives the world at tick k+1
      safety: { from: safety/status, delay: 1 }   # its interventions, for the report
      state: { from: fsm/state, delay: 1 } # for the ground-truth metrics (time in Avoid)
      path: { from: planner/path, delay: 1 }   # for the picture
      forks: { from: mission/forks, delay: 1 } # lift / lower, for a mission with a bin

  # The fleet manager's orders, one leg (corridor and goal) at a time.
  - id: mission
    operator: route
    params: { map: ../maps/factory.geojson, home: charger }
    inputs:
      pose: bridge/pose
      state: { from: fsm/state, delay: 1 }   # the next leg once the FSM reports this one arrived
      forks: bridge/forks                    # whether the forks lifted, and took the bin
      orders: { from: link/orders, delay: 1 }  # from the fleet manager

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

  # The link to the fleet manager (`forkflow fleet`, loopback by default).
  - id: link
    operator: fleet_link
    params: { connect: tls/127.0.0.1:7460 }
    inputs:
      progress: mission/progress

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
